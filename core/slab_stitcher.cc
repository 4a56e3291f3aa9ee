#include "core/slab_stitcher.h"

#include <limits>

#include "absl/strings/str_format.h"

namespace mmt {

absl::Status CheckSharedPlane(int64_t slab, size_t prev_top_count, uint64_t prev_top_hash,
                              size_t bottom_count, uint64_t bottom_hash) {
  if (slab == 0) return absl::OkStatus();
  if (bottom_count != prev_top_count || bottom_hash != prev_top_hash) {
    return absl::InternalError(absl::StrFormat(
        "slab %d: its bottom plane has %d vertices, the slab below's top plane %d (or other "
        "keys): the slabs do not stitch",
        slab, bottom_count, prev_top_count));
  }
  return absl::OkStatus();
}

absl::Status SlabStitcher::Stitch(SurfaceChunk* chunk) {
  if (chunk->slab != expected_slab_) {
    return absl::InternalError(absl::StrFormat("slab %d stitched out of order (expected %d)",
                                               chunk->slab, expected_slab_));
  }
  ++expected_slab_;
  if (absl::Status s = CheckSharedPlane(chunk->slab, prev_top_count_, prev_top_hash_,
                                        chunk->bottom_keys.size(), chunk->bottom_hash);
      !s.ok()) {
    return s;
  }
  const int64_t added = static_cast<int64_t>(chunk->num_new_vertices());
  if (next_vertex_ + added > std::numeric_limits<int32_t>::max()) {
    return absl::ResourceExhaustedError("surface has more than 2^31 - 1 vertices");
  }
  chunk->first_vertex = next_vertex_;
  chunk->bottom_first = prev_top_first_;
  chunk->first_triangle = next_triangle_;
  prev_top_first_ = next_vertex_ + static_cast<int64_t>(chunk->owned.size());
  prev_top_count_ = chunk->top.size();
  prev_top_hash_ = chunk->top_hash;
  next_vertex_ += added;
  next_triangle_ += static_cast<int64_t>(chunk->triangles.size());
  return absl::OkStatus();
}

}  // namespace mmt
