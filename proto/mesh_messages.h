// The response side of the protocol: meshes into bounded blocks (server) and back (client).
#ifndef MMT_PROTO_MESH_MESSAGES_H_
#define MMT_PROTO_MESH_MESSAGES_H_

#include <cstdint>
#include <map>
#include <vector>

#include "absl/status/status.h"
#include "core/grid/grid_transform.h"
#include "core/interface_mesh.h"
#include "core/sweep/mesh_sink.h"
#include "core/volume_mesh.h"
#include "mmt/v1/mesh_service.pb.h"

namespace mmt {

// Where responses go. Send may block while the stream is full; an error stops the work.
class ResponseWriter {
 public:
  virtual ~ResponseWriter() = default;
  virtual absl::Status Send(v1::MeshResponse response) = 0;
};

// Cuts meshes into blocks whose encoded size stays below max_bytes, vertices first, each
// element after the vertices it uses. Whole meshes, or the chunks of a streaming sweep: both
// give the same blocks' contents for the same mesh (a block boundary may fall elsewhere).
// With `grid_points` (pieces), vertex blocks carry the vertices' grid points too.
class MeshEncoder {
 public:
  MeshEncoder(ResponseWriter* out, uint32_t max_bytes, bool grid_points = false)
      : out_(out), max_bytes_(max_bytes), grid_points_(grid_points) {}

  absl::Status Surface(int32_t level, const InterfaceMesh& mesh);
  absl::Status Volume(const VolumeMesh& mesh);
  // A slab's pieces; positions through `transform`, exactly as MeshBuilder makes them.
  absl::Status SurfaceChunk(const mmt::SurfaceChunk& chunk, const GridTransform& transform);
  absl::Status VolumeChunk(const mmt::VolumeChunk& chunk, const GridTransform& transform);

 private:
  // `g`: the grid points, sent with grid_points_.
  absl::Status Vertices(bool surface, int32_t level, int64_t first, const Vec3* p,
                        const GridPoint* g, size_t n);
  absl::Status ChunkVertices(bool surface, const SlabVertices& v, const GridTransform& transform);
  absl::Status Triangles(int32_t level, int64_t first, const Triangle* t, const LabelPair* l, size_t n);
  template <size_t N>
  absl::Status Cells(v1::CellType type, int64_t first, const std::array<int32_t, N>* v,
                     const int32_t* regions, size_t n);
  template <size_t N>
  absl::Status Faces(int64_t first, const std::array<int32_t, N>* v, const LabelPair* l, size_t n);
  // Items of `item_bytes` per message.
  size_t PerMessage(size_t item_bytes) const;

  ResponseWriter* out_;
  uint32_t max_bytes_;
  bool grid_points_;
  std::vector<Vec3> positions_;  // scratch for chunks
  std::vector<GridPoint> grid_;
  std::vector<int32_t> ids_;
};

// Rebuilds the meshes from blocks, checking that they arrive in order and that every element
// uses vertices already sent; DataLoss otherwise (the server's fault). Grid points, when sent,
// go to the meshes' `grid`.
class MeshAssembler {
 public:
  absl::Status Add(const v1::MeshResponse& response);
  std::map<int32_t, InterfaceMesh>& surfaces() { return surfaces_; }  // by level
  VolumeMesh& volume() { return volume_; }

 private:
  std::map<int32_t, InterfaceMesh> surfaces_;
  VolumeMesh volume_;
};

}  // namespace mmt

#endif  // MMT_PROTO_MESH_MESSAGES_H_
