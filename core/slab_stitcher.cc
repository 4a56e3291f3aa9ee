#include "core/slab_stitcher.h"

#include <limits>
#include <utility>

#include "absl/strings/str_format.h"

namespace mmt {
namespace {

// Distinct positions a vertex can take on a horizontal grid plane within one grid column, in
// twelfths: node, x and y edge midpoints, square-diagonal midpoint, and the centroids of the
// square's two triangles for either diagonal.
constexpr int kPlaneSlots = 8;

int PlaneSlot(int rx, int ry) {
  static const auto* const lut = [] {
    auto* t = new std::array<std::array<int8_t, 12>, 12>();
    for (auto& row : *t) row.fill(-1);
    const int pos[kPlaneSlots][2] = {{0, 0}, {6, 0}, {0, 6}, {6, 6},
                                     {4, 4}, {8, 8}, {8, 4}, {4, 8}};
    for (int s = 0; s < kPlaneSlots; ++s) (*t)[pos[s][0]][pos[s][1]] = static_cast<int8_t>(s);
    return t;
  }();
  return (*lut)[rx][ry];
}

}  // namespace

SlabStitcher::SlabStitcher(const VolumeGeometry& g)
    : nx_(g.dims[0]), ny_(g.dims[1]), flip_(g.DirectionDeterminant() < 0), origin_(g.origin) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m_[r * 3 + c] = g.direction[r * 3 + c] * g.spacing[c] / 12.0;
  }
  const size_t n = static_cast<size_t>(nx_ * ny_ * kPlaneSlots);
  prev_.assign(n, -1);
  next_.assign(n, -1);
}

Vec3 SlabStitcher::Position(const GridPoint& g) const {
  Vec3 p;
  for (int r = 0; r < 3; ++r) {
    p[r] = origin_[r] + m_[r * 3 + 0] * g.x + m_[r * 3 + 1] * g.y + m_[r * 3 + 2] * g.z;
  }
  return p;
}

size_t SlabStitcher::PlaneKey(const GridPoint& g) const {
  const int64_t cx = g.x / 12, cy = g.y / 12;
  const int slot = PlaneSlot(g.x - 12 * static_cast<int>(cx), g.y - 12 * static_cast<int>(cy));
  return static_cast<size_t>((cy * nx_ + cx) * kPlaneSlots + slot);
}

absl::Status SlabStitcher::Stitch(SlabSurface* slab, SurfaceChunk* chunk) {
  if (slab->k != expected_k_) {
    return absl::InternalError(
        absl::StrFormat("slab %d stitched out of order (expected %d)", slab->k, expected_k_));
  }
  ++expected_k_;
  // The previous slab's top plane is this slab's bottom plane.
  for (uint32_t key : prev_touched_) prev_[key] = -1;
  prev_touched_.clear();
  std::swap(prev_, next_);
  std::swap(prev_touched_, next_touched_);

  const int32_t bottom = static_cast<int32_t>(12 * slab->k), top = bottom + 12;
  const size_t n = slab->vertices.size();
  if (next_id_ + static_cast<int64_t>(n) > std::numeric_limits<int32_t>::max()) {
    return absl::ResourceExhaustedError("surface has more than 2^31 - 1 vertices");
  }
  local_to_global_.resize(n);
  new_grid_.clear();
  new_positions_.clear();
  const int64_t first = next_id_;
  for (size_t v = 0; v < n; ++v) {
    const GridPoint& g = slab->vertices[v];
    if (g.z == bottom && slab->k > 0) {
      const int32_t id = prev_[PlaneKey(g)];
      if (id >= 0) {
        local_to_global_[v] = id;
        continue;
      }
    }
    const int32_t id = static_cast<int32_t>(next_id_++);
    local_to_global_[v] = id;
    new_grid_.push_back(g);
    new_positions_.push_back(Position(g));
    if (g.z == top) {
      const size_t key = PlaneKey(g);
      next_[key] = id;
      next_touched_.push_back(static_cast<uint32_t>(key));
    }
  }
  for (Triangle& t : slab->triangles) {
    t = {local_to_global_[t[0]], local_to_global_[t[1]], local_to_global_[t[2]]};
    if (flip_) std::swap(t[1], t[2]);
  }
  chunk->slab = slab->k;
  chunk->first_vertex = first;
  chunk->grid = new_grid_;
  chunk->positions = new_positions_;
  chunk->triangles = slab->triangles;
  chunk->labels = slab->labels;
  return absl::OkStatus();
}

}  // namespace mmt
