// Global vertex numbering across slabs, by grid-intrinsic identity.
#ifndef MMT_CORE_SLAB_STITCHER_H_
#define MMT_CORE_SLAB_STITCHER_H_

#include <array>
#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "core/label_volume.h"
#include "core/mesh_sink.h"
#include "core/slab_extractor.h"

namespace mmt {

// Takes slabs in z order. A vertex on the plane shared by slabs k-1 and k keeps the id slab k-1
// gave it; every other vertex gets the next id. The numbering therefore depends only on the
// volume, not on how slabs were scheduled.
class SlabStitcher {
 public:
  explicit SlabStitcher(const VolumeGeometry& geometry);

  // Rewrites `slab` to global ids and fills `chunk` (spans into `slab` and this object, valid
  // until the next call). Fails with ResourceExhausted past 2^31 - 1 vertices.
  absl::Status Stitch(SlabSurface* slab, SurfaceChunk* chunk);

  int64_t num_vertices() const { return next_id_; }

  // Physical position of a grid point (mm).
  Vec3 Position(const GridPoint& g) const;

 private:
  size_t PlaneKey(const GridPoint& g) const;

  int64_t nx_, ny_;
  bool flip_;                      // direction matrix reverses orientation
  std::array<double, 3> origin_;
  std::array<double, 9> m_;        // direction * diag(spacing) / 12, row-major
  int64_t next_id_ = 0;
  int64_t expected_k_ = 0;
  // Global ids of the vertices on the bottom (prev) and top (next) plane of the current slab.
  std::vector<int32_t> prev_, next_;
  std::vector<uint32_t> prev_touched_, next_touched_;
  std::vector<int32_t> local_to_global_;
  std::vector<GridPoint> new_grid_;
  std::vector<Vec3> new_positions_;
};

}  // namespace mmt

#endif  // MMT_CORE_SLAB_STITCHER_H_
