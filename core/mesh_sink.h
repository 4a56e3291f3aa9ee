// Where a sweep delivers finished pieces of mesh, in z order.
#ifndef MMT_CORE_MESH_SINK_H_
#define MMT_CORE_MESH_SINK_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "absl/status/status.h"
#include "core/grid_transform.h"
#include "core/interface_mesh.h"

namespace mmt {

// The finished interface pieces of one cube layer k (between slices k and k+1).
//
// Vertices are numbered locally, in the order the extractor created them; `global_id` maps
// them to the whole mesh's numbering. Vertices first seen in this slab are `new_vertices`
// (increasing local ids) and take global ids first_vertex, first_vertex + 1, ...; the others
// lie on the plane shared with slab k-1 and keep the ids that slab gave them.
struct SurfaceChunk {
  int64_t slab = 0;
  int64_t first_vertex = 0;
  int64_t first_triangle = 0;          // global index of triangles[0]
  Buffer<GridPoint> grid;         // per local vertex (physical position: GridTransform)
  Buffer<Triangle> triangles;     // local ids, counter-clockwise in physical space
  Buffer<LabelPair> labels;       // per triangle
  Buffer<int32_t> global_id;      // per local vertex
  Buffer<int32_t> new_vertices;   // local ids

  Triangle GlobalTriangle(size_t t) const {
    const Triangle& l = triangles[t];
    return {global_id[l[0]], global_id[l[1]], global_id[l[2]]};
  }
  void Clear();
};

// Receives chunks from one thread, in slab order. A non-OK status stops the sweep.
class MeshSink {
 public:
  virtual ~MeshSink() = default;
  virtual absl::Status OnSurfaceChunk(SurfaceChunk chunk) = 0;
};

// Keeps the chunks, then assembles them into one InterfaceMesh in parallel.
class InterfaceMeshBuilder final : public MeshSink {
 public:
  absl::Status OnSurfaceChunk(SurfaceChunk chunk) override;
  // The mesh of all chunks received, positions placed by `transform`; `threads` copy in
  // parallel. Leaves the builder empty.
  InterfaceMesh Build(const GridTransform& transform, int threads);

 private:
  std::vector<SurfaceChunk> chunks_;
};

}  // namespace mmt

#endif  // MMT_CORE_MESH_SINK_H_
