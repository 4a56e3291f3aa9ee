// The response side of the protocol: meshes into bounded blocks (server) and back (client).
#ifndef MMT_PROTO_MESH_MESSAGES_H_
#define MMT_PROTO_MESH_MESSAGES_H_

#include <array>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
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
// MESH_ENCODING_COMPACT packs the arrays (proto/mesh_codec); a whole mesh whose positions are
// all its grid points' map through `transform` (unsmoothed) goes as grid points alone.
class PackingHelpers;

class MeshEncoder {
 public:
  // `pack_threads` > 1: compact chunks' blocks are packed on that many threads (the caller's
  // and helpers of the encoder's own), then sent in order: the same messages as on one.
  MeshEncoder(ResponseWriter* out, uint32_t max_bytes, bool grid_points = false,
              v1::MeshEncoding encoding = v1::MESH_ENCODING_PLAIN, int pack_threads = 1);
  ~MeshEncoder();
  MeshEncoder(const MeshEncoder&) = delete;
  MeshEncoder& operator=(const MeshEncoder&) = delete;

  // The map of the meshes' grid points (needed by Surface and Volume when compact).
  void set_transform(const GridTransform& transform) { transform_.emplace(transform); }
  absl::Status Surface(int32_t level, const InterfaceMesh& mesh);
  // `level`: the blocks' level (0: the lattice volume mesh; k >= 1: the FE mesh of surface
  // level k - 1, which has no grid points).
  absl::Status Volume(const VolumeMesh& mesh, int32_t level = 0);
  // A slab's pieces; positions through `transform`, exactly as MeshBuilder makes them.
  absl::Status SurfaceChunk(const mmt::SurfaceChunk& chunk, const GridTransform& transform);
  absl::Status VolumeChunk(const mmt::VolumeChunk& chunk, const GridTransform& transform);

 private:
  // `g`: the grid points, sent with grid_points_; `from_grid`: p[i] is transform(g[i]) for
  // every i (compact blocks then carry g alone).
  absl::Status Vertices(bool surface, int32_t level, int64_t first, const Vec3* p,
                        const GridPoint* g, size_t n, bool from_grid);
  // Whether every position is its grid point's map (and there are grid points).
  bool FromGrid(const Buffer<Vec3>& positions, const Buffer<GridPoint>& grid) const;
  // Compact blocks of items [0, n): `fill(i, m, r)` fills r with items [i, i + m); a block
  // over max_bytes_ is split in two.
  template <typename Fill>
  absl::Status SendPacked(size_t n, size_t raw_item_bytes, const Fill& fill);
  absl::Status ChunkVertices(bool surface, const SlabVertices& v, const GridTransform& transform);
  absl::Status Triangles(int32_t level, int64_t first, const Triangle* t, const LabelPair* l, size_t n);
  template <size_t N>
  absl::Status Cells(v1::CellType type, int64_t first, const std::array<int32_t, N>* v,
                     const int32_t* regions, size_t n);
  template <size_t N>
  absl::Status Faces(int64_t first, const std::array<int32_t, N>* v, const LabelPair* l, size_t n);
  // Items of `item_bytes` per message (the raw arrays' size, plain or, before packing, compact).
  size_t PerMessage(size_t item_bytes) const;

  // The compact blocks' contents: items [i, i + m) of the arrays given.
  void FillVertices(bool surface, int32_t level, int64_t first, const Vec3* p, const GridPoint* g,
                    size_t i, size_t m, bool from_grid, v1::MeshResponse* r) const;
  void FillTriangles(int32_t level, int64_t first, const Triangle* t, const LabelPair* l, size_t i,
                     size_t m, v1::MeshResponse* r) const;
  template <size_t N>
  void FillCells(v1::CellType type, int64_t first, const std::array<int32_t, N>* v,
                 const int32_t* regions, size_t i, size_t m, v1::MeshResponse* r) const;
  template <size_t N>
  void FillFaces(int64_t first, const std::array<int32_t, N>* v, const LabelPair* l, size_t i,
                 size_t m, v1::MeshResponse* r) const;

  // A compact chunk's message: items [begin, begin + count) of one of its arrays (`kind`: 0 the
  // vertices, then the elements in the order they are sent).
  struct Part {
    int kind;
    size_t begin, count;
  };
  // The grid points and globalised ids of the part being packed: one per packing thread, and
  // the one-thread path's (kept from slab to slab: no allocation, no zero fill per slab).
  struct PartScratch {
    Buffer<GridPoint> grid;
    Buffer<Triangle> triangles;
    Buffer<std::array<int32_t, 4>> quads;
    Buffer<std::array<int32_t, 5>> pyramids;
    Buffer<std::array<int32_t, 6>> prisms;
    template <size_t N>
    Buffer<std::array<int32_t, N>>& Ids() {
      if constexpr (N == 3) return triangles;
      if constexpr (N == 4) return quads;
      if constexpr (N == 5) return pyramids;
      if constexpr (N == 6) return prisms;
    }
  };
  using PartFill = std::function<void(PartScratch&, const Part&, v1::MeshResponse*)>;
  // Appends to parts_ the messages of `n` items of `item_bytes`, as the serial path cuts them.
  void AddParts(int kind, size_t n, size_t item_bytes);
  // Fills parts_ on the team, then sends them in order; a part packed over max_bytes_ goes
  // through `serial` instead (which splits it as the one-thread path does).
  absl::Status SendParts(const PartFill& fill,
                         const std::function<absl::Status(const Part&)>& serial);
  absl::Status SurfaceChunkParts(const mmt::SurfaceChunk& chunk);
  absl::Status VolumeChunkParts(const mmt::VolumeChunk& chunk);

  ResponseWriter* out_;
  uint32_t max_bytes_;
  bool grid_points_;
  bool compact_;
  std::optional<GridTransform> transform_;
  int32_t volume_level_ = 0;  // of the volume blocks being sent
  // The one-thread path's scratch for chunks, kept from slab to slab.
  Buffer<Vec3> positions_;
  PartScratch scratch_;
  // Packing on several threads (pack_threads > 1, compact chunks).
  std::unique_ptr<PackingHelpers> team_;
  std::vector<PartScratch> part_scratch_;  // one per team member
  std::vector<Part> parts_;
  std::vector<v1::MeshResponse> packed_parts_;
};

// Rebuilds the meshes from blocks, checking that they arrive in order and that every element
// uses vertices already sent; DataLoss otherwise (the server's fault). Grid points, when sent,
// go to the meshes' `grid`. Plain blocks are appended as they come; compact ones are checked
// and kept (packed, a fraction of the mesh's size) until Finish, which sizes every array once
// and decodes the blocks in parallel into their places. Compact vertex blocks that carry grid
// points alone get their positions through `transform` (the meshed geometry's), exactly as the
// server computes them; without it, such blocks are an error. Without `keep_grid`, compact
// blocks' grid points serve only to compute positions and the meshes' `grid` stays empty (a
// whole-volume call: nothing on the client needs them; pieces keep them for the join).
class MeshAssembler {
 public:
  MeshAssembler() = default;
  explicit MeshAssembler(const GridTransform& transform, bool keep_grid = true)
      : transform_(transform), keep_grid_(keep_grid) {}
  ~MeshAssembler();
  MeshAssembler(const MeshAssembler&) = delete;
  MeshAssembler& operator=(const MeshAssembler&) = delete;

  // Before the first block: reserves address space for the meshes of `voxels` (surface level
  // 0, volume) and decodes compact blocks as they come, on `decoders` (>= 1) threads of its
  // own, each taking the next block, into their final places (pages touched in bulk just
  // before), overlapping decoding with the transfer. Blocks beyond the reservation wait for
  // Finish as without it; so do all when the reservation cannot be had. The meshes are the
  // same either way (blocks fill disjoint ranges).
  void ReserveFor(int64_t voxels, bool surface, bool volume, int decoders = 1);

  absl::Status Add(v1::MeshResponse response);
  // After the last block, before the meshes are read; `threads` >= 1 decode.
  absl::Status Finish(int threads = 1);
  std::map<int32_t, InterfaceMesh>& surfaces() { return surfaces_; }  // by level
  VolumeMesh& volume() { return volumes_[0]; }  // the lattice volume mesh (level 0)
  std::map<int32_t, VolumeMesh>& volumes() { return volumes_; }  // by level (see the .proto)

 private:
  enum class Mode { kUnknown, kPlain, kCompact };
  // Items announced so far: vertices; elements by kind (surface: [0] triangles; volume:
  // tetrahedra, pyramids, prisms, face triangles, face quads); grid: -1 unknown, 0, 1.
  struct Counts {
    size_t vertices = 0;
    std::array<size_t, 5> elements{};
    int grid = -1;
  };
  // A compact block, its first item's index, (elements) the vertices sent before it, and
  // where its two arrays go (set by Bind; the second null for vertices whose grid is not kept).
  struct Pending {
    v1::MeshResponse block;
    size_t at = 0, vertices = 0;
    std::array<void*, 2> to{};
    std::array<size_t, 2> bytes{};
    uint64_t sequence = 0;  // queued blocks: the order they came in
  };
  // f(array, second array or null) for the mesh arrays block `r` fills.
  template <typename F>
  void Arrays(const v1::MeshResponse& r, F&& f);
  void Bind(Pending* p);
  void DecodeQueued();
  void StopDecoder();
  absl::Status AddPlain(const v1::MeshResponse& response);
  absl::Status AddCompact(v1::MeshResponse response);
  absl::Status Decode(const Pending& pending);

  std::optional<GridTransform> transform_;
  bool keep_grid_ = true;
  Mode mode_ = Mode::kUnknown;
  std::map<int32_t, Counts> surface_counts_;
  std::map<int32_t, Counts> volume_counts_;  // by level
  std::vector<Pending> pending_;
  // Blocks decoded as they come (after ReserveFor).
  std::vector<std::thread> decoders_;
  std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::deque<Pending> queue_;
  bool closing_ = false;
  uint64_t queued_ = 0;        // blocks queued so far (under queue_mu_)
  // The decoders' error of the earliest block in stream order, whichever decoder met it first
  // (under queue_mu_), so that the same stream ends with the same message.
  absl::Status queued_error_;
  uint64_t queued_error_sequence_ = 0;
  std::map<int32_t, InterfaceMesh> surfaces_;
  std::map<int32_t, VolumeMesh> volumes_;
};

}  // namespace mmt

#endif  // MMT_PROTO_MESH_MESSAGES_H_
