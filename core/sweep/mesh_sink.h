// The pieces of mesh a sweep produces per cube layer, and where they go.
#ifndef MMT_CORE_SWEEP_MESH_SINK_H_
#define MMT_CORE_SWEEP_MESH_SINK_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "core/buffer.h"
#include "core/grid/grid_transform.h"
#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt {

// A vertex on one of a slab's horizontal planes: its key on the plane (unique per position;
// (column_y * nx + column_x) * 8 + slot) and its grid point.
struct PlaneVertex {
  uint32_t key;
  GridPoint grid;
};

// The vertices one output (surface or volume) of cube layer k uses, numbered canonically:
//   owned   first made by this slab and not on its top plane (for k = 0 this includes the bottom
//           plane), in creation order: global ids first_vertex + n;
//   top     on the top plane (z = k + 1), sorted by plane key: global ids
//           first_vertex + owned.size() + n;
//   bottom  on the bottom plane (k > 0): the slab below's top vertices, same set, same order:
//           global ids bottom_first + n.
// The numbering depends only on the volume, never on threads or scheduling. Pieces refer to
// vertices by tagged references (index << 2) | kind: kind kOwned indexes `owned`, kTop the top
// vertices in creation order (see top_rank), kBottom the bottom ones (see bottom_rank).
//
// The first slab of a SlicePiece above z = 0 has an open bottom: no slab below in this sweep
// makes its bottom vertices, so it lists them itself, in key order (the order the piece below
// ends with), before its own: global ids bottom_first + n, and first_vertex = bottom_first +
// open_bottom.size().
struct SlabVertices {
  static constexpr int32_t kOwned = 0, kTop = 1, kBottom = 2;

  int64_t first_vertex = 0;
  int64_t bottom_first = 0;
  Buffer<GridPoint> open_bottom;  // empty but for an open bottom
  Buffer<GridPoint> owned;
  Buffer<PlaneVertex> top;       // sorted by key once finalised
  Buffer<uint32_t> top_rank;     // creation index -> index in `top`
  Buffer<uint32_t> bottom_keys;  // creation order
  Buffer<uint32_t> bottom_rank;  // creation index -> rank among the bottom keys
  uint64_t top_hash = 0, bottom_hash = 0;  // of the key sets (stitching check)

  // Orders the top vertices by key and fills the ranks and hashes; keys are below `plane_keys`.
  void Finalize(size_t plane_keys);
  void Clear();
  size_t ReservedBytes() const;  // memory held by the buffers, used or not

  // The vertices this slab lists: global ids first_new() + n, n < num_new().
  size_t num_new() const { return open_bottom.size() + owned.size() + top.size(); }
  int64_t first_new() const { return first_vertex - static_cast<int64_t>(open_bottom.size()); }
  const GridPoint& New(size_t n) const {
    if (n < open_bottom.size()) return open_bottom[n];
    n -= open_bottom.size();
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
  template <size_t N>
  std::array<int32_t, N> Global(const std::array<int32_t, N>& refs) const {
    std::array<int32_t, N> out;
    for (size_t i = 0; i < N; ++i) out[i] = GlobalId(refs[i]);
    return out;
  }

 private:
  Buffer<PlaneVertex> sort_scratch_;
  std::vector<uint32_t> key_scratch_;
};

// The interface pieces of cube layer k (between slices k and k+1).
struct SurfaceChunk {
  int64_t slab = 0;
  int64_t first_triangle = 0;      // global index of triangles[0]
  SlabVertices vertices;
  Buffer<Triangle> triangles;      // tagged references
  Buffer<LabelPair> labels;        // per triangle

  Triangle GlobalTriangle(size_t t) const { return vertices.Global(triangles[t]); }
  void Clear();
  size_t ReservedBytes() const;
};

// The volume pieces of cube layer k; cells and faces as in VolumeMesh, by tagged reference.
struct VolumeChunk {
  int64_t slab = 0;
  // Global index of the first of each kind of piece.
  int64_t first_tet = 0, first_pyramid = 0, first_prism = 0, first_face_triangle = 0,
          first_face_quad = 0;
  SlabVertices vertices;
  Buffer<Tetrahedron> tets;
  Buffer<int32_t> tet_regions;
  Buffer<Pyramid> pyramids;
  Buffer<int32_t> pyramid_regions;
  Buffer<Prism> prisms;
  Buffer<int32_t> prism_regions;
  Buffer<Triangle> face_triangles;
  Buffer<LabelPair> face_triangle_labels;
  Buffer<Quad> face_quads;
  Buffer<LabelPair> face_quad_labels;

  void Clear();
  size_t ReservedBytes() const;
};

// Receives chunks from one thread, in slab order (for a slab, the surface chunk first); a chunk
// is valid during the call only. A non-OK status stops the sweep.
class MeshSink {
 public:
  virtual ~MeshSink() = default;
  virtual absl::Status OnSurfaceChunk(const SurfaceChunk& chunk) { return absl::OkStatus(); }
  virtual absl::Status OnVolumeChunk(const VolumeChunk& chunk) { return absl::OkStatus(); }
};

// Appends the chunks into one InterfaceMesh and one VolumeMesh (the streaming counterpart of
// MeshVolume's direct assembly; both give identical meshes).
class MeshBuilder final : public MeshSink {
 public:
  explicit MeshBuilder(const GridTransform& transform) : transform_(transform) {}
  absl::Status OnSurfaceChunk(const SurfaceChunk& chunk) override;
  absl::Status OnVolumeChunk(const VolumeChunk& chunk) override;
  InterfaceMesh& surface() { return surface_; }
  VolumeMesh& volume() { return volume_; }

 private:
  GridTransform transform_;
  InterfaceMesh surface_;
  VolumeMesh volume_;
};

}  // namespace mmt

#endif  // MMT_CORE_SWEEP_MESH_SINK_H_
