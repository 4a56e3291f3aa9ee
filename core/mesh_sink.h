// The pieces of mesh a sweep produces per cube layer, and where they go.
#ifndef MMT_CORE_MESH_SINK_H_
#define MMT_CORE_MESH_SINK_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "core/buffer.h"
#include "core/grid_transform.h"
#include "core/interface_mesh.h"

namespace mmt {

// A vertex on one of a slab's horizontal planes: its key on the plane (unique per position;
// (column_y * nx + column_x) * 8 + slot) and its grid point.
struct PlaneVertex {
  uint32_t key;
  GridPoint grid;
};

// The interface pieces of cube layer k (between slices k and k+1), numbered canonically:
//   owned   vertices first made by this slab that are not on its top plane (for k = 0 this
//           includes the bottom plane), in creation order: global ids first_vertex + n;
//   top     vertices on the top plane (z = k + 1), sorted by plane key: global ids
//           first_vertex + owned.size() + n;
//   bottom  vertices on the bottom plane (k > 0): the previous slab's top vertices, same set,
//           same order: global ids bottom_first + n.
// The numbering depends only on the volume, never on threads or scheduling. Triangles refer to
// vertices by tagged references: (index << 2) | kind, kind 0 owned (index into owned), 1 top
// (index in creation order, see top_rank), 2 bottom (index in creation order, see bottom_rank).
struct SurfaceChunk {
  static constexpr int32_t kOwned = 0, kTop = 1, kBottom = 2;

  int64_t slab = 0;
  int64_t first_vertex = 0;
  int64_t bottom_first = 0;
  int64_t first_triangle = 0;

  Buffer<GridPoint> owned;
  Buffer<PlaneVertex> top;           // sorted by key once finalised
  Buffer<uint32_t> top_rank;         // creation index -> index in `top`
  Buffer<uint32_t> bottom_keys;      // creation order
  Buffer<uint32_t> bottom_rank;      // creation index -> rank among the bottom keys
  uint64_t top_hash = 0, bottom_hash = 0;  // of the sorted key sets (stitching check)
  Buffer<Triangle> triangles;        // tagged references
  Buffer<LabelPair> labels;          // per triangle
  // Scratch for Finalize.
  Buffer<PlaneVertex> sort_scratch;
  std::vector<uint32_t> key_scratch;

  // Orders the top vertices by key and fills the ranks and hashes (after extraction); plane
  // keys are below `plane_keys`.
  void Finalize(size_t plane_keys);
  void Clear();

  size_t num_new_vertices() const { return owned.size() + top.size(); }
  // The n-th vertex first seen in this slab, in global id order.
  const GridPoint& NewVertex(size_t n) const {
    return n < owned.size() ? owned[n] : top[n - owned.size()].grid;
  }
  int32_t GlobalId(int32_t ref) const {
    const int32_t index = ref >> 2;
    switch (ref & 3) {
      case kOwned:
        return static_cast<int32_t>(first_vertex + index);
      case kTop:
        return static_cast<int32_t>(first_vertex + owned.size() + top_rank[index]);
      default:
        return static_cast<int32_t>(bottom_first + bottom_rank[index]);
    }
  }
  Triangle GlobalTriangle(size_t t) const {
    const Triangle& r = triangles[t];
    return {GlobalId(r[0]), GlobalId(r[1]), GlobalId(r[2])};
  }
};

// Receives chunks from one thread, in slab order; a chunk is valid during the call only. A
// non-OK status stops the sweep.
class MeshSink {
 public:
  virtual ~MeshSink() = default;
  virtual absl::Status OnSurfaceChunk(const SurfaceChunk& chunk) = 0;
};

// Appends the chunks into one InterfaceMesh (the streaming counterpart of MeshVolume's direct
// assembly; both give identical meshes).
class InterfaceMeshBuilder final : public MeshSink {
 public:
  explicit InterfaceMeshBuilder(const GridTransform& transform) : transform_(transform) {}
  absl::Status OnSurfaceChunk(const SurfaceChunk& chunk) override;
  InterfaceMesh& mesh() { return mesh_; }

 private:
  GridTransform transform_;
  InterfaceMesh mesh_;
};

}  // namespace mmt

#endif  // MMT_CORE_MESH_SINK_H_
