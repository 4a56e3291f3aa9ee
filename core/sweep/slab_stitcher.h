// Global vertex numbering across slabs (see SlabVertices' canonical numbering).
#ifndef MMT_CORE_SWEEP_SLAB_STITCHER_H_
#define MMT_CORE_SWEEP_SLAB_STITCHER_H_

#include <cstdint>

#include "absl/status/status.h"
#include "core/sweep/mesh_sink.h"

namespace mmt {

// Takes one output's finalised slab vertices in z order and sets their global bases. Checks
// that each slab's bottom plane holds exactly the slab below's top-plane vertices (every vertex
// on a shared plane is used on both sides of it); a mismatch is an internal error, never a
// silently wrong mesh.
//
// A sweep over a SlicePiece starts at slab `first_slab`; when that is above 0 its bottom is
// open (see SlabVertices) and numbered first, from 0.
class SlabStitcher {
 public:
  explicit SlabStitcher(int64_t first_slab = 0) : expected_slab_(first_slab), first_slab_(first_slab) {}
  absl::Status Stitch(int64_t slab, SlabVertices* vertices);
  int64_t num_vertices() const { return next_vertex_; }

 private:
  int64_t next_vertex_ = 0;
  int64_t expected_slab_ = 0;
  int64_t first_slab_ = 0;
  int64_t prev_top_first_ = 0;
  size_t prev_top_count_ = 0;
  uint64_t prev_top_hash_ = 0;
};

}  // namespace mmt

#endif  // MMT_CORE_SWEEP_SLAB_STITCHER_H_
