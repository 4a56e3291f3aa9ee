// Global vertex numbering across slabs, by grid-intrinsic identity.
#ifndef MMT_CORE_SLAB_STITCHER_H_
#define MMT_CORE_SLAB_STITCHER_H_

#include <array>
#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "core/mesh_sink.h"
#include "core/slab_extractor.h"

namespace mmt {

// Takes slabs in z order. A vertex on the plane shared by slabs k-1 and k keeps the id slab k-1
// gave it; every other vertex gets the next id. The numbering therefore depends only on the
// volume, not on how slabs were scheduled.
class SlabStitcher {
 public:
  explicit SlabStitcher(const std::array<int64_t, 3>& dims);

  // Fills chunk->global_id, new_vertices, first_vertex and first_triangle, given the chunk's
  // vertices on its bottom and top planes. Fails with ResourceExhausted past 2^31 - 1 vertices.
  absl::Status Stitch(const std::vector<PlaneVertex>& bottom, const std::vector<PlaneVertex>& top,
                      SurfaceChunk* chunk);

  int64_t num_vertices() const { return next_vertex_; }
  int64_t num_triangles() const { return next_triangle_; }

 private:
  int64_t next_vertex_ = 0;
  int64_t next_triangle_ = 0;
  int64_t expected_slab_ = 0;
  // Global ids of the previous slab's top-plane vertices by plane key; -1 where none.
  std::vector<int32_t> plane_;
  std::vector<uint32_t> plane_keys_;  // keys set in plane_
};

}  // namespace mmt

#endif  // MMT_CORE_SLAB_STITCHER_H_
