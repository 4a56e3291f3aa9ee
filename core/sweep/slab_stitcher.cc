#include "core/sweep/slab_stitcher.h"

#include <limits>

#include "absl/strings/str_format.h"

namespace mmt {

absl::Status SlabStitcher::Stitch(int64_t slab, SlabVertices* v) {
  if (slab != expected_slab_) {
    return absl::InternalError(
        absl::StrFormat("slab %d stitched out of order (expected %d)", slab, expected_slab_));
  }
  ++expected_slab_;
  if (slab > first_slab_ && (v->bottom_keys.size() != prev_top_count_ || v->bottom_hash != prev_top_hash_)) {
    return absl::InternalError(absl::StrFormat(
        "slab %d: its bottom plane has %d vertices, the slab below's top plane %d (or other "
        "keys): the slabs do not stitch",
        slab, v->bottom_keys.size(), prev_top_count_));
  }
  const int64_t added = static_cast<int64_t>(v->num_new());
  if (next_vertex_ + added > std::numeric_limits<int32_t>::max()) {
    return absl::ResourceExhaustedError("mesh has more than 2^31 - 1 vertices");
  }
  if (slab == first_slab_) prev_top_first_ = next_vertex_;  // the open bottom, if any
  v->first_vertex = next_vertex_ + static_cast<int64_t>(v->open_bottom.size());
  v->bottom_first = prev_top_first_;
  prev_top_first_ = v->first_vertex + static_cast<int64_t>(v->owned.size());
  prev_top_count_ = v->top.size();
  prev_top_hash_ = v->top_hash;
  next_vertex_ += added;
  return absl::OkStatus();
}

}  // namespace mmt
