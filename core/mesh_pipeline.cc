#include "core/mesh_pipeline.h"

#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/mode_downsample.h"
#include "core/status_macros.h"
#include "core/thread_pool.h"

namespace mmt {

absl::StatusOr<std::unique_ptr<MeshPipeline>> MeshPipeline::Create(
    const VolumeGeometry& input, LabelType type, const MeshOptions& options, MeshSink* sink,
    const ExecutionContext* context) {
  MMT_RETURN_IF_ERROR(ValidateGeometry(input));
  std::unique_ptr<MeshPipeline> p(new MeshPipeline());
  p->input_geometry_ = input;
  p->type_ = type;
  p->crop_ = options.crop;
  p->cropped_geometry_ = input;
  if (options.crop.has_value()) {
    MMT_ASSIGN_OR_RETURN(p->cropped_geometry_, CroppedGeometry(input, *options.crop));
    MMT_RETURN_IF_ERROR(ValidateGeometry(p->cropped_geometry_));
  }
  p->mesh_geometry_ = p->cropped_geometry_;
  if (options.downsample != 1) {
    MMT_ASSIGN_OR_RETURN(p->mesh_geometry_,
                         DownsampledGeometry(p->cropped_geometry_, options.downsample));
    p->downsampler_ =
        std::make_unique<ModeDownsampler>(p->cropped_geometry_, type, options.downsample);
  }
  SweepOptions sweep;
  sweep.threads = ResolveThreadCount(options.threads);
  MMT_ASSIGN_OR_RETURN(p->sweep_, SlabSweep::Create(p->mesh_geometry_, type, sweep, sink, context));
  return p;
}

absl::Status MeshPipeline::AddSlice(SliceRef slice) {
  const int64_t k = input_slices_++;
  if (k >= input_geometry_.dims[2]) {
    return absl::InvalidArgumentError(
        absl::StrFormat("more slices than the volume's %d along z", input_geometry_.dims[2]));
  }
  if (crop_.has_value()) {
    if (k < crop_->begin[2] || k >= crop_->end[2]) return absl::OkStatus();
    const bool full_rows = crop_->begin[0] == 0 && crop_->end[0] == input_geometry_.dims[0] &&
                           crop_->begin[1] == 0 && crop_->end[1] == input_geometry_.dims[1];
    if (!full_rows) {
      auto cropped = std::make_shared<std::vector<uint8_t>>(
          static_cast<size_t>(cropped_geometry_.slice_voxels()) * LabelTypeSize(type_));
      CropSlice(slice.data, input_geometry_.dims[0], *crop_, LabelTypeSize(type_),
                cropped->data());
      slice = SliceRef{cropped->data(), cropped};
    }
  }
  if (downsampler_ != nullptr) {
    std::shared_ptr<const std::vector<uint8_t>> out = downsampler_->AddSlice(slice.data);
    if (out == nullptr) return absl::OkStatus();
    slice = SliceRef{out->data(), out};
  }
  return sweep_->AddSlice(std::move(slice));
}

absl::Status MeshPipeline::Finish() {
  if (input_slices_ != input_geometry_.dims[2]) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "volume ended after %d of %d slices", input_slices_, input_geometry_.dims[2]));
  }
  return sweep_->Finish();
}

absl::StatusOr<MeshResult> MeshVolume(const LabelVolume& volume, const MeshOptions& options,
                                      const ExecutionContext& context) {
  InterfaceMeshBuilder builder;
  MMT_ASSIGN_OR_RETURN(std::unique_ptr<MeshPipeline> pipeline,
                       MeshPipeline::Create(volume.geometry(), volume.type(), options, &builder,
                                            &context));
  for (int64_t k = 0; k < volume.geometry().dims[2]; ++k) {
    MMT_RETURN_IF_ERROR(pipeline->AddSlice(SliceRef{volume.slice(k), nullptr}));
  }
  MMT_RETURN_IF_ERROR(pipeline->Finish());
  MeshResult result;
  result.mesh_geometry = pipeline->mesh_geometry();
  result.surface =
      builder.Build(GridTransform(result.mesh_geometry), ResolveThreadCount(options.threads));
  return result;
}

}  // namespace mmt
