#include "proto/slab_stream.h"

#include <utility>

#include "absl/strings/str_format.h"
#include "proto/slab_codec.h"

namespace mmt {

SlabStream::SlabStream(const VolumeRequest& request, int64_t max_labels)
    : type_(request.type),
      codec_(request.codec),
      piece_(request.job.mesh.piece.has_value()),
      first_slice_(request.job.mesh.piece ? request.job.mesh.piece->first_slice : 0),
      end_slice_(request.job.mesh.piece ? request.job.mesh.piece->end_slice : request.geometry.dims[2]),
      slice_voxels_(request.geometry.dims[0] * request.geometry.dims[1]),
      slice_bytes_(static_cast<size_t>(slice_voxels_) * LabelTypeSize(request.type)),
      max_labels_(max_labels),
      next_slice_(first_slice_) {}

double SlabStream::fraction() const {
  return static_cast<double>(next_slice_ - first_slice_) / static_cast<double>(end_slice_ - first_slice_);
}

absl::StatusOr<std::shared_ptr<const std::string>> SlabStream::Accept(const v1::Slab& slab) {
  const char* what = piece_ ? "piece" : "volume";
  if (complete()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("a slab came after the %s's last slice (%d)", what, end_slice_ - 1));
  }
  if (slab.first_slice() != next_slice_) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "a slab starts at slice %d where slice %d was due (slices go in order, each once)",
        slab.first_slice(), next_slice_));
  }
  if (slab.slice_count() < 1 || slab.slice_count() > end_slice_ - next_slice_) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "a slab of %d slices at slice %d does not fit the %s's slices %d to %d", slab.slice_count(),
        next_slice_, what, first_slice_, end_slice_ - 1));
  }
  auto data = std::make_shared<std::string>();
  if (absl::Status d = DecompressSlab(codec_, slab.data(), slab.slice_count() * slice_bytes_, data.get());
      !d.ok()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("slab at slice %d: %s", next_slice_, std::string(d.message())));
  }
  MergeLabelCounts(CountLabels(reinterpret_cast<const uint8_t*>(data->data()), type_,
                               slab.slice_count() * slice_voxels_),
                   &labels_);
  if (static_cast<int64_t>(labels_.size()) > max_labels_) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "the volume has more than %d labels, this server's --max-labels", max_labels_));
  }
  next_slice_ += slab.slice_count();
  return std::shared_ptr<const std::string>(std::move(data));
}

absl::Status SlabStream::CheckComplete() const {
  if (complete()) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat(
      "the upload ended after %d of the %s's %d slices", next_slice_ - first_slice_,
      piece_ ? "piece" : "volume", end_slice_ - first_slice_));
}

}  // namespace mmt
