#include "core/slab_stitcher.h"

#include <limits>

#include "absl/strings/str_format.h"

namespace mmt {

SlabStitcher::SlabStitcher(const std::array<int64_t, 3>& dims)
    : plane_(SlabExtractor::PlaneKeyCount(dims), -1) {}

absl::Status SlabStitcher::Stitch(const std::vector<PlaneVertex>& bottom,
                                  const std::vector<PlaneVertex>& top, SurfaceChunk* chunk) {
  if (chunk->slab != expected_slab_) {
    return absl::InternalError(absl::StrFormat("slab %d stitched out of order (expected %d)",
                                               chunk->slab, expected_slab_));
  }
  ++expected_slab_;
  const size_t n = chunk->grid.size();
  if (next_vertex_ + static_cast<int64_t>(n) > std::numeric_limits<int32_t>::max()) {
    return absl::ResourceExhaustedError("surface has more than 2^31 - 1 vertices");
  }
  chunk->first_vertex = next_vertex_;
  chunk->first_triangle = next_triangle_;
  // Bottom-plane vertices were numbered by the previous slab (every interface vertex on a
  // shared plane is used on both sides of it).
  chunk->global_id.assign(n, -1);
  if (chunk->slab > 0) {
    for (const PlaneVertex& p : bottom) chunk->global_id[p.local] = plane_[p.key];
  }
  for (uint32_t key : plane_keys_) plane_[key] = -1;
  plane_keys_.clear();
  chunk->new_vertices.clear();
  for (size_t v = 0; v < n; ++v) {
    if (chunk->global_id[v] >= 0) continue;
    chunk->global_id[v] = static_cast<int32_t>(next_vertex_++);
    chunk->new_vertices.push_back(static_cast<int32_t>(v));
  }
  for (const PlaneVertex& p : top) {
    plane_[p.key] = chunk->global_id[p.local];
    plane_keys_.push_back(p.key);
  }
  next_triangle_ += static_cast<int64_t>(chunk->triangles.size());
  return absl::OkStatus();
}

}  // namespace mmt
