// The slabs of one upload, checked and decompressed in order: each starts at the next slice,
// fits the volume and decompresses to exactly its slices, and the volume's distinct labels stay
// within a limit. The server's request-stream parser past the header (and a fuzz target's).
#ifndef MMT_PROTO_SLAB_STREAM_H_
#define MMT_PROTO_SLAB_STREAM_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"
#include "mmt/v1/mesh_service.pb.h"
#include "proto/request_messages.h"

namespace mmt {

class SlabStream {
 public:
  // `request`: a parsed header (ParseVolumeHeader). `max_labels` >= 1.
  SlabStream(const VolumeRequest& request, int64_t max_labels);

  // The slab's slices, decompressed (slice_count() * slice_bytes() bytes), or InvalidArgument
  // naming what is wrong: out of order, too many slices, a payload of the wrong size or
  // corrupt, too many labels, or a slab after the last slice.
  absl::StatusOr<std::shared_ptr<const std::string>> Accept(const v1::Slab& slab);
  // OK when every slice has come; else InvalidArgument saying how many did (the upload ended).
  absl::Status CheckComplete() const;

  bool complete() const { return next_slice_ == end_slice_; }
  int64_t next_slice() const { return next_slice_; }  // of the volume
  double fraction() const;  // of the upload (the piece's slices, for a piece) come so far
  size_t slice_bytes() const { return slice_bytes_; }
  const LabelCounts& labels() const { return labels_; }

 private:
  LabelType type_;
  v1::Codec codec_;
  bool piece_;
  int64_t first_slice_, end_slice_;  // of the upload: the volume's, or the piece's
  int64_t slice_voxels_;
  size_t slice_bytes_;
  int64_t max_labels_;
  int64_t next_slice_;
  LabelCounts labels_;
};

}  // namespace mmt

#endif  // MMT_PROTO_SLAB_STREAM_H_
