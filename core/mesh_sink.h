// Where a sweep delivers finished pieces of mesh, in z order.
#ifndef MMT_CORE_MESH_SINK_H_
#define MMT_CORE_MESH_SINK_H_

#include <cstdint>
#include <span>

#include "absl/status/status.h"
#include "core/interface_mesh.h"

namespace mmt {

// The finished interface pieces of one cube layer. Vertex ids are global: this chunk's new
// vertices are first_vertex, first_vertex + 1, ...; its triangles may also use vertices of
// earlier chunks. The spans are valid during the sink call only.
struct SurfaceChunk {
  int64_t slab = 0;
  int64_t first_vertex = 0;
  std::span<const GridPoint> grid;
  std::span<const Vec3> positions;
  std::span<const Triangle> triangles;
  std::span<const LabelPair> labels;
};

// Receives chunks from one thread, in slab order. A non-OK status stops the sweep.
class MeshSink {
 public:
  virtual ~MeshSink() = default;
  virtual absl::Status OnSurfaceChunk(const SurfaceChunk& chunk) = 0;
};

// Collects the chunks into one InterfaceMesh.
class InterfaceMeshBuilder final : public MeshSink {
 public:
  absl::Status OnSurfaceChunk(const SurfaceChunk& chunk) override {
    mesh_.grid.insert(mesh_.grid.end(), chunk.grid.begin(), chunk.grid.end());
    mesh_.positions.insert(mesh_.positions.end(), chunk.positions.begin(), chunk.positions.end());
    mesh_.triangles.insert(mesh_.triangles.end(), chunk.triangles.begin(), chunk.triangles.end());
    mesh_.labels.insert(mesh_.labels.end(), chunk.labels.begin(), chunk.labels.end());
    return absl::OkStatus();
  }
  InterfaceMesh& mesh() { return mesh_; }

 private:
  InterfaceMesh mesh_;
};

}  // namespace mmt

#endif  // MMT_CORE_MESH_SINK_H_
