// Global vertex numbering across slabs (see SurfaceChunk's canonical numbering).
#ifndef MMT_CORE_SLAB_STITCHER_H_
#define MMT_CORE_SLAB_STITCHER_H_

#include <cstdint>

#include "absl/status/status.h"
#include "core/mesh_sink.h"
#include "core/slab_extractor.h"

namespace mmt {

// Takes finalised chunks in z order and sets their global bases. Checks that each slab's
// bottom plane holds exactly the previous slab's top-plane vertices (every interface vertex
// on a shared plane is used on both sides of it); a mismatch is an internal error, never a
// silently wrong mesh.
class SlabStitcher {
 public:
  absl::Status Stitch(SurfaceChunk* chunk);

  int64_t num_vertices() const { return next_vertex_; }
  int64_t num_triangles() const { return next_triangle_; }

 private:
  int64_t next_vertex_ = 0;
  int64_t next_triangle_ = 0;
  int64_t expected_slab_ = 0;
  int64_t prev_top_first_ = 0;
  size_t prev_top_count_ = 0;
  uint64_t prev_top_hash_ = 0;
};

// The check Stitch makes, for drivers that number slabs themselves: slab `slab`'s bottom plane
// (count and key-set hash) against the top plane of slab `slab` - 1.
absl::Status CheckSharedPlane(int64_t slab, size_t prev_top_count, uint64_t prev_top_hash,
                              size_t bottom_count, uint64_t bottom_hash);

}  // namespace mmt

#endif  // MMT_CORE_SLAB_STITCHER_H_
