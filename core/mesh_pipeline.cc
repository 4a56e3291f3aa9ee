#include "core/mesh_pipeline.h"

#include <cstring>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/grid/mode_downsample.h"
#include "core/status_macros.h"
#include "core/sweep/cube_table.h"
#include "core/sweep/mesh_extraction.h"
#include "core/thread_pool.h"

namespace mmt {

absl::StatusOr<VolumeGeometry> MeshedGeometry(const VolumeGeometry& input, const MeshOptions& options) {
  MMT_RETURN_IF_ERROR(ValidateGeometry(input));
  VolumeGeometry g = input;
  if (options.crop.has_value()) {
    MMT_ASSIGN_OR_RETURN(g, CroppedGeometry(input, *options.crop));
    MMT_RETURN_IF_ERROR(ValidateGeometry(g));
  }
  if (options.downsample != 1) {
    MMT_ASSIGN_OR_RETURN(g, DownsampledGeometry(g, options.downsample));
  }
  return g;
}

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
  if (!options.surface && !options.volume) {
    return absl::InvalidArgumentError("nothing to mesh: ask for the surface, the volume or both");
  }
  p->end_slice_ = input.dims[2];
  if (options.piece.has_value()) {
    if (options.crop.has_value() || options.downsample != 1) {
      return absl::InvalidArgumentError(
          "a piece is meshed as it comes: crop and downsample the volume before splitting it");
    }
    p->first_slice_ = p->input_slices_ = options.piece->first_slice;
    p->end_slice_ = options.piece->end_slice;
  }
  SweepOptions sweep;
  sweep.piece = options.piece;
  sweep.extract = ExtractOptionsFor(options);
  sweep.threads = ResolveThreadCount(options.threads);
  sweep.max_slabs_in_flight = options.max_slabs_in_flight;
  MMT_ASSIGN_OR_RETURN(p->sweep_, SlabSweep::Create(p->mesh_geometry_, type, sweep, sink, context));
  return p;
}

MeshPipeline::~MeshPipeline() = default;

absl::Status MeshPipeline::AddSlice(SliceRef slice) {
  const int64_t k = input_slices_++;
  if (k >= end_slice_) {
    return absl::InvalidArgumentError(
        absl::StrFormat("more slices than the volume's %d along z", end_slice_));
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
  if (input_slices_ != end_slice_) {
    return absl::InvalidArgumentError(absl::StrFormat("volume ended after %d of %d slices",
                                                      input_slices_ - first_slice_,
                                                      end_slice_ - first_slice_));
  }
  return sweep_->Finish();
}

ExtractOptions ExtractOptionsFor(const MeshOptions& options) {
  ExtractOptions e;
  e.surface = options.surface;
  e.volume = options.volume;
  e.pure_tets = options.pure_tets;
  e.excluded = LabelSet(options.exclude);
  return e;
}

absl::StatusOr<LabelVolume> PrepareVolume(const LabelVolume& volume, const MeshOptions& options) {
  const VolumeGeometry& input = volume.geometry();
  VolumeGeometry cropped = input;
  if (options.crop.has_value()) {
    MMT_ASSIGN_OR_RETURN(cropped, CroppedGeometry(input, *options.crop));
  }
  VolumeGeometry meshed = cropped;
  if (options.downsample != 1) {
    MMT_ASSIGN_OR_RETURN(meshed, DownsampledGeometry(cropped, options.downsample));
  }
  MMT_ASSIGN_OR_RETURN(LabelVolume out, LabelVolume::Create(meshed, volume.type()));
  std::unique_ptr<ModeDownsampler> downsampler;
  if (options.downsample != 1) {
    downsampler = std::make_unique<ModeDownsampler>(cropped, volume.type(), options.downsample);
  }
  std::vector<uint8_t> row_buffer(downsampler ? volume.label_size() * cropped.slice_voxels() : 0);
  const int64_t z0 = options.crop ? options.crop->begin[2] : 0;
  const int64_t z1 = options.crop ? options.crop->end[2] : input.dims[2];
  int64_t out_k = 0;
  for (int64_t k = z0; k < z1; ++k) {
    // The cropped slice k goes straight to its place, or through the downsampler.
    uint8_t* target = downsampler ? row_buffer.data() : out.mutable_bytes().data() + (k - z0) * out.slice_bytes();
    if (options.crop.has_value()) {
      CropSlice(volume.slice(k), input.dims[0], *options.crop, volume.label_size(), target);
    } else {
      std::memcpy(target, volume.slice(k), volume.slice_bytes());
    }
    if (downsampler) {
      std::shared_ptr<const std::vector<uint8_t>> reduced = downsampler->AddSlice(target);
      if (reduced != nullptr) {
        std::memcpy(out.mutable_bytes().data() + out_k++ * out.slice_bytes(), reduced->data(),
                    out.slice_bytes());
      }
    }
  }
  return out;
}

absl::StatusOr<MeshResult> MeshVolume(const LabelVolume& volume, const MeshOptions& options,
                                      const ExecutionContext& context) {
  if (options.piece.has_value()) {
    return absl::InvalidArgumentError("pieces are meshed as they stream in (MeshPipeline)");
  }
  const bool prepare = options.crop.has_value() || options.downsample != 1;
  LabelVolume prepared;
  if (prepare) {
    MMT_ASSIGN_OR_RETURN(prepared, PrepareVolume(volume, options));
  }
  const LabelVolume& meshed = prepare ? prepared : volume;
  if (!options.surface && !options.volume) {
    return absl::InvalidArgumentError("nothing to mesh: ask for the surface, the volume or both");
  }
  MMT_ASSIGN_OR_RETURN(ExtractedMeshes meshes,
                       ExtractMeshes(meshed, ExtractOptionsFor(options),
                                     ResolveThreadCount(options.threads), context));
  MeshResult result;
  result.mesh_geometry = meshed.geometry();
  result.surface = std::move(meshes.surface);
  result.volume = std::move(meshes.volume);
  return result;
}

void BuildAllCubeCases() {
  const cube::CubeTable& table = cube::CubeTable::Get();
  for (int i = 0; i < 2 * cube::kNumPartitions; ++i) table.entry(i);
}

}  // namespace mmt
