#include "proto/slab_stream.h"

#include <utility>

#include "absl/strings/str_format.h"
#include "proto/slab_codec.h"

namespace mmt {

SlabStream::SlabStream(const VolumeRequest& request, int64_t max_labels)
    : type_(request.type),
      codec_(request.codec),
      slices_(request.geometry.dims[2]),
      slice_voxels_(request.geometry.dims[0] * request.geometry.dims[1]),
      slice_bytes_(static_cast<size_t>(slice_voxels_) * LabelTypeSize(request.type)),
      max_labels_(max_labels) {}

absl::StatusOr<std::shared_ptr<const std::string>> SlabStream::Accept(const v1::Slab& slab) {
  if (complete()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("a slab came after the volume's last slice (%d)", slices_ - 1));
  }
  if (slab.first_slice() != next_slice_) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "a slab starts at slice %d where slice %d was due (slices go in order, each once)",
        slab.first_slice(), next_slice_));
  }
  if (slab.slice_count() < 1 || slab.slice_count() > slices_ - next_slice_) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "a slab of %d slices at slice %d does not fit the volume's %d slices", slab.slice_count(),
        next_slice_, slices_));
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
  return absl::InvalidArgumentError(
      absl::StrFormat("the upload ended after %d of the volume's %d slices", next_slice_, slices_));
}

}  // namespace mmt
