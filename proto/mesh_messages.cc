#include "proto/mesh_messages.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <new>
#include <bit>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <tuple>
#include <cstring>
#include <string>

#include "absl/strings/str_format.h"
#include "core/prefault.h"
#include "core/status_macros.h"
#include "proto/mesh_codec.h"

namespace mmt {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the wire format is little-endian and is copied as is");

// Room for a block's tags, lengths and scalars.
constexpr size_t kMessageOverhead = 256;
// Compact blocks: raw items per block, in multiples of the bound (packed, they shrink 4-10x).
constexpr size_t kCompactRawFactor = 4;

template <typename T>
std::string Bytes(const T* data, size_t n) {
  return std::string(reinterpret_cast<const char*>(data), n * sizeof(T));
}

absl::Status InOrder(int64_t first, size_t have, const char* what) {
  if (first != static_cast<int64_t>(have)) {
    return absl::DataLossError(
        absl::StrFormat("server sent %s from %d, expected %d", what, first, have));
  }
  return absl::OkStatus();
}

}  // namespace

// Threads that join a loop of the caller's while it runs: Run(n, body) runs body(worker, i)
// for i in [0, n), items handed out in increasing order, the caller as worker 0; it returns
// once every item is done, without waiting for helpers that did not get to the loop (on a
// loaded machine a helper may wake only after the caller has done all items alone).
class PackingHelpers {
 public:
  explicit PackingHelpers(int threads) {
    for (int w = 1; w < threads; ++w) helpers_.emplace_back([this, w] { Help(w); });
  }
  ~PackingHelpers() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stopping_ = true;
    }
    start_.notify_all();
    for (std::thread& t : helpers_) t.join();
  }
  int size() const { return static_cast<int>(helpers_.size()) + 1; }

  void Run(size_t n, const std::function<void(int, size_t)>& body) {
    if (n <= 1 || helpers_.empty()) {
      for (size_t i = 0; i < n; ++i) body(0, i);
      return;
    }
    uint64_t generation;
    {
      std::lock_guard<std::mutex> lock(mu_);
      generation = ++generation_;
      body_ = &body;
      n_ = n;
      done_ = 0;
      state_.store(generation << 32);
    }
    start_.notify_all();
    Items(0, generation, n, body);
    std::unique_lock<std::mutex> lock(mu_);
    finished_.wait(lock, [&] { return done_ == n; });
  }

 private:
  // Items of loop `generation` while it has any: claimed one at a time (the claim fails once
  // the loop is over, so body and n are still the loop's when an item is had).
  void Items(int worker, uint64_t generation, size_t n, const std::function<void(int, size_t)>& body) {
    for (;;) {
      uint64_t s = state_.load();
      size_t i;
      do {
        i = static_cast<size_t>(s & 0xffffffffu);
        if ((s >> 32) != (generation & 0xffffffffu) || i >= n) return;
      } while (!state_.compare_exchange_weak(s, s + 1));
      body(worker, i);
      bool last;
      {
        std::lock_guard<std::mutex> lock(mu_);
        last = ++done_ == n;
      }
      if (last) finished_.notify_all();
    }
  }
  void Help(int worker) {
    uint64_t seen = 0;
    for (;;) {
      const std::function<void(int, size_t)>* body;
      size_t n;
      {
        std::unique_lock<std::mutex> lock(mu_);
        start_.wait(lock, [&] { return stopping_ || generation_ != seen; });
        if (stopping_) return;
        seen = generation_;
        body = body_;
        n = n_;
      }
      Items(worker, seen, n, *body);
    }
  }

  std::mutex mu_;
  std::condition_variable start_, finished_;
  uint64_t generation_ = 0;
  const std::function<void(int, size_t)>* body_ = nullptr;
  size_t n_ = 0, done_ = 0;
  bool stopping_ = false;
  std::atomic<uint64_t> state_{0};  // the loop's generation (low 32 bits) << 32 | its next item
  std::vector<std::thread> helpers_;
};

MeshEncoder::MeshEncoder(ResponseWriter* out, uint32_t max_bytes, bool grid_points,
                         v1::MeshEncoding encoding, int pack_threads)
    : out_(out), max_bytes_(max_bytes), grid_points_(grid_points),
      compact_(encoding == v1::MESH_ENCODING_COMPACT) {
  if (compact_ && pack_threads > 1) {
    team_ = std::make_unique<PackingHelpers>(pack_threads);
    part_scratch_.resize(static_cast<size_t>(team_->size()));
  }
}

MeshEncoder::~MeshEncoder() = default;

size_t MeshEncoder::PerMessage(size_t item_bytes) const {
  const size_t room = max_bytes_ > kMessageOverhead ? max_bytes_ - kMessageOverhead : 1;
  // Compact: raw arrays of several times the bound pack into about one bound's worth (a block
  // that packs larger is split).
  return std::max<size_t>(1, (compact_ ? kCompactRawFactor * room : room) / item_bytes);
}

template <typename Fill>
absl::Status MeshEncoder::SendPacked(size_t n, size_t raw_item_bytes, const Fill& fill) {
  const size_t per = PerMessage(raw_item_bytes);
  // Ranges [begin, end) still to send, last on top (split halves go first-half first).
  std::vector<std::pair<size_t, size_t>> todo;
  for (size_t i = n; i > 0;) {
    const size_t begin = i > per ? i - per : 0;
    todo.emplace_back(begin, i);
    i = begin;
  }
  while (!todo.empty()) {
    const auto [begin, end] = todo.back();
    todo.pop_back();
    v1::MeshResponse r;
    fill(begin, end - begin, &r);
    if (r.ByteSizeLong() > max_bytes_ && end - begin > 1) {
      const size_t mid = begin + (end - begin) / 2;
      todo.emplace_back(mid, end);
      todo.emplace_back(begin, mid);
      continue;
    }
    if (absl::Status s = out_->Send(std::move(r)); !s.ok()) return s;
  }
  return absl::OkStatus();
}

bool MeshEncoder::FromGrid(const Buffer<Vec3>& positions, const Buffer<GridPoint>& grid) const {
  if (!transform_.has_value() || grid.size() != positions.size()) return false;
  for (size_t i = 0; i < grid.size(); ++i) {
    const Vec3 p = (*transform_)(grid[i]);
    if (std::memcmp(&p, &positions[i], sizeof(Vec3)) != 0) return false;
  }
  return true;
}

void MeshEncoder::FillVertices(bool surface, int32_t level, int64_t first, const Vec3* p,
                               const GridPoint* g, size_t i, size_t m, bool from_grid,
                               v1::MeshResponse* r) const {
  const bool grid = from_grid || grid_points_;
  auto fill = [&](auto* v) {
    v->set_first_vertex(first + static_cast<int64_t>(i));
    v->set_count(static_cast<int64_t>(m));
    if (grid) v->set_packed_grid(PackGridPoints(g + i, m));
    if (!from_grid) v->set_packed_positions(PackPositions(p + i, m));
  };
  if (surface) {
    r->mutable_surface_vertices()->set_level(level);
    fill(r->mutable_surface_vertices());
  } else {
    r->mutable_volume_vertices()->set_level(volume_level_);
    fill(r->mutable_volume_vertices());
  }
}

void MeshEncoder::FillTriangles(int32_t level, int64_t first, const Triangle* t, const LabelPair* l,
                                size_t i, size_t m, v1::MeshResponse* r) const {
  v1::SurfaceTriangles* b = r->mutable_surface_triangles();
  b->set_level(level);
  b->set_first_triangle(first + static_cast<int64_t>(i));
  b->set_count(static_cast<int64_t>(m));
  b->set_packed_vertices(PackElementIds(t[i].data(), m, 3));
  b->set_packed_labels(PackLabels(l[i].data(), m, 2));
}

template <size_t N>
void MeshEncoder::FillCells(v1::CellType type, int64_t first, const std::array<int32_t, N>* v,
                            const int32_t* regions, size_t i, size_t m, v1::MeshResponse* r) const {
  v1::VolumeCells* b = r->mutable_volume_cells();
  b->set_level(volume_level_);
  b->set_type(type);
  b->set_first_cell(first + static_cast<int64_t>(i));
  b->set_count(static_cast<int64_t>(m));
  b->set_packed_vertices(PackElementIds(v[i].data(), m, N));
  b->set_packed_regions(PackLabels(regions + i, m, 1));
}

template <size_t N>
void MeshEncoder::FillFaces(int64_t first, const std::array<int32_t, N>* v, const LabelPair* l,
                            size_t i, size_t m, v1::MeshResponse* r) const {
  v1::VolumeFaces* b = r->mutable_volume_faces();
  b->set_level(volume_level_);
  b->set_quads(N == 4);
  b->set_first_face(first + static_cast<int64_t>(i));
  b->set_count(static_cast<int64_t>(m));
  b->set_packed_vertices(PackElementIds(v[i].data(), m, N));
  b->set_packed_labels(PackLabels(l[i].data(), m, 2));
}

absl::Status MeshEncoder::Vertices(bool surface, int32_t level, int64_t first, const Vec3* p,
                                   const GridPoint* g, size_t n, bool from_grid) {
  if (compact_) {
    const bool grid = from_grid || grid_points_;
    return SendPacked(n, (grid ? sizeof(GridPoint) : 0) + (from_grid ? 0 : sizeof(Vec3)),
                      [&](size_t i, size_t m, v1::MeshResponse* r) {
                        FillVertices(surface, level, first, p, g, i, m, from_grid, r);
                      });
  }
  const size_t per = PerMessage(sizeof(Vec3) + (grid_points_ ? sizeof(GridPoint) : 0));
  for (size_t i = 0; i < n; i += per) {
    const size_t m = std::min(per, n - i);
    v1::MeshResponse r;
    if (surface) {
      v1::SurfaceVertices* v = r.mutable_surface_vertices();
      v->set_level(level);
      v->set_first_vertex(first + static_cast<int64_t>(i));
      v->set_positions(Bytes(p + i, m));
      if (grid_points_) v->set_grid(Bytes(g + i, m));
    } else {
      v1::VolumeVertices* v = r.mutable_volume_vertices();
      v->set_level(volume_level_);
      v->set_first_vertex(first + static_cast<int64_t>(i));
      v->set_positions(Bytes(p + i, m));
      if (grid_points_) v->set_grid(Bytes(g + i, m));
    }
    if (absl::Status s = out_->Send(std::move(r)); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status MeshEncoder::Triangles(int32_t level, int64_t first, const Triangle* t,
                                    const LabelPair* l, size_t n) {
  if (compact_) {
    return SendPacked(n, sizeof(Triangle) + sizeof(LabelPair), [&](size_t i, size_t m, v1::MeshResponse* r) {
      FillTriangles(level, first, t, l, i, m, r);
    });
  }
  const size_t per = PerMessage(sizeof(Triangle) + sizeof(LabelPair));
  for (size_t i = 0; i < n; i += per) {
    const size_t m = std::min(per, n - i);
    v1::MeshResponse r;
    v1::SurfaceTriangles* b = r.mutable_surface_triangles();
    b->set_level(level);
    b->set_first_triangle(first + static_cast<int64_t>(i));
    b->set_vertices(Bytes(t + i, m));
    b->set_labels(Bytes(l + i, m));
    if (absl::Status s = out_->Send(std::move(r)); !s.ok()) return s;
  }
  return absl::OkStatus();
}

template <size_t N>
absl::Status MeshEncoder::Cells(v1::CellType type, int64_t first, const std::array<int32_t, N>* v,
                                const int32_t* regions, size_t n) {
  if (compact_) {
    return SendPacked(n, sizeof(std::array<int32_t, N>) + sizeof(int32_t),
                      [&](size_t i, size_t m, v1::MeshResponse* r) {
                        FillCells(type, first, v, regions, i, m, r);
                      });
  }
  const size_t per = PerMessage(sizeof(std::array<int32_t, N>) + sizeof(int32_t));
  for (size_t i = 0; i < n; i += per) {
    const size_t m = std::min(per, n - i);
    v1::MeshResponse r;
    v1::VolumeCells* b = r.mutable_volume_cells();
    b->set_level(volume_level_);
    b->set_type(type);
    b->set_first_cell(first + static_cast<int64_t>(i));
    b->set_vertices(Bytes(v + i, m));
    b->set_regions(Bytes(regions + i, m));
    if (absl::Status s = out_->Send(std::move(r)); !s.ok()) return s;
  }
  return absl::OkStatus();
}

template <size_t N>
absl::Status MeshEncoder::Faces(int64_t first, const std::array<int32_t, N>* v, const LabelPair* l,
                                size_t n) {
  if (compact_) {
    return SendPacked(n, sizeof(std::array<int32_t, N>) + sizeof(LabelPair),
                      [&](size_t i, size_t m, v1::MeshResponse* r) {
                        FillFaces(first, v, l, i, m, r);
                      });
  }
  const size_t per = PerMessage(sizeof(std::array<int32_t, N>) + sizeof(LabelPair));
  for (size_t i = 0; i < n; i += per) {
    const size_t m = std::min(per, n - i);
    v1::MeshResponse r;
    v1::VolumeFaces* b = r.mutable_volume_faces();
    b->set_level(volume_level_);
    b->set_quads(N == 4);
    b->set_first_face(first + static_cast<int64_t>(i));
    b->set_vertices(Bytes(v + i, m));
    b->set_labels(Bytes(l + i, m));
    if (absl::Status s = out_->Send(std::move(r)); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status MeshEncoder::Surface(int32_t level, const InterfaceMesh& m) {
  if (grid_points_ && m.grid.size() != m.num_vertices()) {
    return absl::InternalError("a surface without grid points, which the call asks for");
  }
  const bool from_grid = compact_ && FromGrid(m.positions, m.grid);
  if (absl::Status s = Vertices(true, level, 0, m.positions.data(), m.grid.data(), m.num_vertices(), from_grid);
      !s.ok()) {
    return s;
  }
  return Triangles(level, 0, m.triangles.data(), m.labels.data(), m.num_triangles());
}

absl::Status MeshEncoder::Volume(const VolumeMesh& m, int32_t level) {
  volume_level_ = level;
  struct Reset {
    int32_t* level;
    ~Reset() { *level = 0; }
  } reset{&volume_level_};
  if (grid_points_ && level == 0 && m.grid.size() != m.num_vertices()) {
    return absl::InternalError("a volume mesh without grid points, which the call asks for");
  }
  const bool from_grid = compact_ && FromGrid(m.positions, m.grid);
  if (absl::Status s = Vertices(false, 0, 0, m.positions.data(), m.grid.data(), m.num_vertices(), from_grid);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = Cells(v1::CELL_TYPE_TETRAHEDRON, 0, m.tets.data(), m.tet_regions.data(), m.tets.size());
      !s.ok()) {
    return s;
  }
  if (absl::Status s = Cells(v1::CELL_TYPE_PYRAMID, 0, m.pyramids.data(), m.pyramid_regions.data(),
                             m.pyramids.size());
      !s.ok()) {
    return s;
  }
  if (absl::Status s = Cells(v1::CELL_TYPE_PRISM, 0, m.prisms.data(), m.prism_regions.data(), m.prisms.size());
      !s.ok()) {
    return s;
  }
  if (absl::Status s = Faces(0, m.face_triangles.data(), m.face_triangle_labels.data(), m.face_triangles.size());
      !s.ok()) {
    return s;
  }
  return Faces(0, m.face_quads.data(), m.face_quad_labels.data(), m.face_quads.size());
}

absl::Status MeshEncoder::ChunkVertices(bool surface, const SlabVertices& v,
                                        const GridTransform& transform) {
  // In message-sized batches, so that a big slab costs no full copy. Compact blocks carry the
  // grid points alone: the positions are their map.
  const size_t per_vertex =
      PerMessage(compact_ ? sizeof(GridPoint) : sizeof(Vec3) + (grid_points_ ? sizeof(GridPoint) : 0));
  for (size_t n = 0; n < v.num_new(); n += per_vertex) {
    const size_t m = std::min(per_vertex, v.num_new() - n);
    ResizeScratch(&scratch_.grid, m);
    for (size_t i = 0; i < m; ++i) scratch_.grid[i] = v.New(n + i);
    if (!compact_) {
      ResizeScratch(&positions_, m);
      for (size_t i = 0; i < m; ++i) positions_[i] = transform(scratch_.grid[i]);
    }
    if (absl::Status s = Vertices(surface, 0, v.first_new() + static_cast<int64_t>(n), positions_.data(),
                                  scratch_.grid.data(), m, /*from_grid=*/true);
        !s.ok()) {
      return s;
    }
  }
  return absl::OkStatus();
}

void MeshEncoder::AddParts(int kind, size_t n, size_t item_bytes) {
  const size_t per = PerMessage(item_bytes);
  for (size_t i = 0; i < n; i += per) parts_.push_back({kind, i, std::min(per, n - i)});
}

absl::Status MeshEncoder::SendParts(const PartFill& fill,
                                    const std::function<absl::Status(const Part&)>& serial) {
  // All of a slab's parts packed, then sent: its packed messages (about a quarter of its
  // arrays) are held at once; packing in waves of a few parts cost more waiting than it saved.
  packed_parts_.clear();
  packed_parts_.resize(parts_.size());
  team_->Run(parts_.size(), [&](int worker, size_t k) {
    fill(part_scratch_[static_cast<size_t>(worker)], parts_[k], &packed_parts_[k]);
  });
  for (size_t k = 0; k < parts_.size(); ++k) {
    v1::MeshResponse& r = packed_parts_[k];
    absl::Status s = r.ByteSizeLong() > max_bytes_ && parts_[k].count > 1 ? serial(parts_[k])
                                                                          : out_->Send(std::move(r));
    r.Clear();
    if (!s.ok()) return s;
  }
  return absl::OkStatus();
}

// Compact chunks on several threads: the messages the one-thread path below sends, in the same
// order (the same item ranges, each packed alone; grid points alone, as ChunkVertices sends).
absl::Status MeshEncoder::SurfaceChunkParts(const mmt::SurfaceChunk& c) {
  const SlabVertices& v = c.vertices;
  parts_.clear();
  AddParts(0, v.num_new(), sizeof(GridPoint));
  AddParts(1, c.triangles.size(), sizeof(Triangle) + sizeof(LabelPair));
  return SendParts(
      [&](PartScratch& s, const Part& p, v1::MeshResponse* r) {
        if (p.kind == 0) {
          ResizeScratch(&s.grid, p.count);
          for (size_t i = 0; i < p.count; ++i) s.grid[i] = v.New(p.begin + i);
          FillVertices(true, 0, v.first_new() + static_cast<int64_t>(p.begin), nullptr,
                       s.grid.data(), 0, p.count, /*from_grid=*/true, r);
          return;
        }
        Buffer<Triangle>& g = s.Ids<3>();
        ResizeScratch(&g, p.count);
        for (size_t i = 0; i < p.count; ++i) g[i] = c.GlobalTriangle(p.begin + i);
        FillTriangles(0, c.first_triangle + static_cast<int64_t>(p.begin), g.data(),
                      c.labels.data() + p.begin, 0, p.count, r);
      },
      [&](const Part& p) -> absl::Status {
        PartScratch& s = part_scratch_[0];
        if (p.kind == 0) {
          ResizeScratch(&s.grid, p.count);
          for (size_t i = 0; i < p.count; ++i) s.grid[i] = v.New(p.begin + i);
          return Vertices(true, 0, v.first_new() + static_cast<int64_t>(p.begin), nullptr,
                          s.grid.data(), p.count, /*from_grid=*/true);
        }
        Buffer<Triangle>& g = s.Ids<3>();
        ResizeScratch(&g, p.count);
        for (size_t i = 0; i < p.count; ++i) g[i] = c.GlobalTriangle(p.begin + i);
        return Triangles(0, c.first_triangle + static_cast<int64_t>(p.begin), g.data(),
                         c.labels.data() + p.begin, p.count);
      });
}

absl::Status MeshEncoder::VolumeChunkParts(const mmt::VolumeChunk& c) {
  const SlabVertices& v = c.vertices;
  parts_.clear();
  AddParts(0, v.num_new(), sizeof(GridPoint));
  AddParts(1, c.tets.size(), sizeof(Tetrahedron) + sizeof(int32_t));
  AddParts(2, c.pyramids.size(), sizeof(Pyramid) + sizeof(int32_t));
  AddParts(3, c.prisms.size(), sizeof(Prism) + sizeof(int32_t));
  AddParts(4, c.face_triangles.size(), sizeof(Triangle) + sizeof(LabelPair));
  AddParts(5, c.face_quads.size(), sizeof(std::array<int32_t, 4>) + sizeof(LabelPair));
  // Globalises a part's ids into `s`, then fills (one thread) or sends (`send`) it.
  auto elements = [&](PartScratch& s, const Part& p, auto&& fill) {
    auto ids = [&](const auto& refs) {
      using Array = typename std::decay_t<decltype(refs)>::value_type;
      Buffer<Array>& g = s.template Ids<std::tuple_size_v<Array>>();
      ResizeScratch(&g, p.count);
      for (size_t i = 0; i < p.count; ++i) g[i] = v.Global(refs[p.begin + i]);
      return g.data();
    };
    const int64_t at = static_cast<int64_t>(p.begin);
    switch (p.kind) {
      case 1:
        return fill([&](auto* r) { FillCells(v1::CELL_TYPE_TETRAHEDRON, c.first_tet + at, ids(c.tets), c.tet_regions.data() + p.begin, 0, p.count, r); },
                    [&] { return Cells(v1::CELL_TYPE_TETRAHEDRON, c.first_tet + at, ids(c.tets), c.tet_regions.data() + p.begin, p.count); });
      case 2:
        return fill([&](auto* r) { FillCells(v1::CELL_TYPE_PYRAMID, c.first_pyramid + at, ids(c.pyramids), c.pyramid_regions.data() + p.begin, 0, p.count, r); },
                    [&] { return Cells(v1::CELL_TYPE_PYRAMID, c.first_pyramid + at, ids(c.pyramids), c.pyramid_regions.data() + p.begin, p.count); });
      case 3:
        return fill([&](auto* r) { FillCells(v1::CELL_TYPE_PRISM, c.first_prism + at, ids(c.prisms), c.prism_regions.data() + p.begin, 0, p.count, r); },
                    [&] { return Cells(v1::CELL_TYPE_PRISM, c.first_prism + at, ids(c.prisms), c.prism_regions.data() + p.begin, p.count); });
      case 4:
        return fill([&](auto* r) { FillFaces(c.first_face_triangle + at, ids(c.face_triangles), c.face_triangle_labels.data() + p.begin, 0, p.count, r); },
                    [&] { return Faces(c.first_face_triangle + at, ids(c.face_triangles), c.face_triangle_labels.data() + p.begin, p.count); });
      default:
        return fill([&](auto* r) { FillFaces(c.first_face_quad + at, ids(c.face_quads), c.face_quad_labels.data() + p.begin, 0, p.count, r); },
                    [&] { return Faces(c.first_face_quad + at, ids(c.face_quads), c.face_quad_labels.data() + p.begin, p.count); });
    }
  };
  auto grid = [&](PartScratch& s, const Part& p) {
    ResizeScratch(&s.grid, p.count);
    for (size_t i = 0; i < p.count; ++i) s.grid[i] = v.New(p.begin + i);
    return s.grid.data();
  };
  return SendParts(
      [&](PartScratch& s, const Part& p, v1::MeshResponse* r) {
        if (p.kind == 0) {
          FillVertices(false, 0, v.first_new() + static_cast<int64_t>(p.begin), nullptr, grid(s, p),
                       0, p.count, /*from_grid=*/true, r);
          return;
        }
        elements(s, p, [&](auto&& fill, auto&&) {
          fill(r);
          return absl::OkStatus();
        }).IgnoreError();  // filling cannot fail
      },
      [&](const Part& p) -> absl::Status {
        PartScratch& s = part_scratch_[0];
        if (p.kind == 0) {
          return Vertices(false, 0, v.first_new() + static_cast<int64_t>(p.begin), nullptr,
                          grid(s, p), p.count, /*from_grid=*/true);
        }
        return elements(s, p, [&](auto&&, auto&& send) { return send(); });
      });
}

absl::Status MeshEncoder::SurfaceChunk(const mmt::SurfaceChunk& c, const GridTransform& transform) {
  if (team_ != nullptr) return SurfaceChunkParts(c);
  if (absl::Status s = ChunkVertices(true, c.vertices, transform); !s.ok()) return s;
  const size_t per_triangle = PerMessage(sizeof(Triangle) + sizeof(LabelPair));
  Buffer<Triangle>& global = scratch_.Ids<3>();
  for (size_t n = 0; n < c.triangles.size(); n += per_triangle) {
    const size_t m = std::min(per_triangle, c.triangles.size() - n);
    ResizeScratch(&global, m);
    for (size_t i = 0; i < m; ++i) global[i] = c.GlobalTriangle(n + i);
    if (absl::Status s = Triangles(0, c.first_triangle + static_cast<int64_t>(n), global.data(),
                                   c.labels.data() + n, m);
        !s.ok()) {
      return s;
    }
  }
  return absl::OkStatus();
}

absl::Status MeshEncoder::VolumeChunk(const mmt::VolumeChunk& c, const GridTransform& transform) {
  if (team_ != nullptr) return VolumeChunkParts(c);
  const SlabVertices& v = c.vertices;
  if (absl::Status s = ChunkVertices(false, v, transform); !s.ok()) return s;
  // Cells and faces of one kind, globalised a message at a time; `send` encodes a batch.
  auto batches = [&](const auto& refs, int64_t first, size_t item_bytes, auto&& send) -> absl::Status {
    using Array = typename std::decay_t<decltype(refs)>::value_type;
    const size_t per = PerMessage(item_bytes);
    Buffer<Array>& global = scratch_.Ids<std::tuple_size_v<Array>>();
    for (size_t n = 0; n < refs.size(); n += per) {
      const size_t m = std::min(per, refs.size() - n);
      ResizeScratch(&global, m);
      for (size_t i = 0; i < m; ++i) global[i] = v.Global(refs[n + i]);
      if (absl::Status s = send(first + static_cast<int64_t>(n), global.data(), n, m); !s.ok()) return s;
    }
    return absl::OkStatus();
  };
  auto cells = [&](v1::CellType type, const auto& refs, const Buffer<int32_t>& regions, int64_t first) {
    using Array = typename std::decay_t<decltype(refs)>::value_type;
    return batches(refs, first, sizeof(Array) + sizeof(int32_t),
                   [&](int64_t at, const Array* g, size_t n, size_t m) {
                     return Cells(type, at, g, regions.data() + n, m);
                   });
  };
  auto faces = [&](const auto& refs, const Buffer<LabelPair>& labels, int64_t first) {
    using Array = typename std::decay_t<decltype(refs)>::value_type;
    return batches(refs, first, sizeof(Array) + sizeof(LabelPair),
                   [&](int64_t at, const Array* g, size_t n, size_t m) {
                     return Faces(at, g, labels.data() + n, m);
                   });
  };
  if (absl::Status s = cells(v1::CELL_TYPE_TETRAHEDRON, c.tets, c.tet_regions, c.first_tet); !s.ok()) return s;
  if (absl::Status s = cells(v1::CELL_TYPE_PYRAMID, c.pyramids, c.pyramid_regions, c.first_pyramid); !s.ok()) {
    return s;
  }
  if (absl::Status s = cells(v1::CELL_TYPE_PRISM, c.prisms, c.prism_regions, c.first_prism); !s.ok()) return s;
  if (absl::Status s = faces(c.face_triangles, c.face_triangle_labels, c.first_face_triangle); !s.ok()) {
    return s;
  }
  return faces(c.face_quads, c.face_quad_labels, c.first_face_quad);
}

namespace {

// Appends `bytes` (whole items) to `to`; DataLoss when they do not divide evenly. Returns the
// items appended, through `items`.
template <typename Item>
absl::Status AppendBytes(const std::string& bytes, const char* what, Buffer<Item>* to, size_t* items) {
  if (bytes.size() % sizeof(Item) != 0) {
    return absl::DataLossError(
        absl::StrFormat("server sent %s of %d bytes, not whole items", what, bytes.size()));
  }
  *items = bytes.size() / sizeof(Item);
  const size_t at = to->size();
  to->resize(at + *items);
  if (*items > 0) std::memcpy(to->data() + at, bytes.data(), bytes.size());
  return absl::OkStatus();
}

// A plain vertex block's positions, and its grid points when it has them (every block of a
// mesh, or none).
template <typename Block>
absl::Status AppendVertices(const Block& b, const char* what, Buffer<Vec3>* positions, Buffer<GridPoint>* grid) {
  const bool had_grid = !positions->empty() && grid->size() == positions->size();
  size_t n = 0, g = 0;
  if (absl::Status s = AppendBytes(b.positions(), what, positions, &n); !s.ok()) return s;
  if (b.grid().empty() && !had_grid) return absl::OkStatus();
  if (absl::Status s = AppendBytes(b.grid(), what, grid, &g); !s.ok()) return s;
  if (grid->size() != positions->size()) {
    return absl::DataLossError(absl::StrFormat(
        "server sent %s with grid points for %d of %d", what, grid->size(), positions->size()));
  }
  return absl::OkStatus();
}

// The vertex ids of items [from, from + items) of `to` all below `vertices`.
template <size_t N>
absl::Status Known(const Buffer<std::array<int32_t, N>>& to, size_t from, size_t items, size_t vertices,
                   const char* what) {
  for (size_t i = from; i < from + items; ++i) {
    for (int32_t id : to[i]) {
      if (id < 0 || static_cast<size_t>(id) >= vertices) {
        return absl::DataLossError(
            absl::StrFormat("server sent %s using vertex %d before sending it", what, id));
      }
    }
  }
  return absl::OkStatus();
}

// A plain block of items and their per-item data (labels or regions), appended together.
template <size_t N, typename Data>
absl::Status AppendElements(const std::string& ids, const std::string& data, size_t vertices,
                            const char* what, Buffer<std::array<int32_t, N>>* to, Buffer<Data>* to_data) {
  size_t n = 0, m = 0;
  const size_t before = to->size(), data_before = to_data->size();
  if (absl::Status s = AppendBytes(ids, what, to, &n); !s.ok()) return s;
  if (absl::Status s = AppendBytes(data, what, to_data, &m); !s.ok()) return s;
  if (n != m) {
    to->resize(before);
    to_data->resize(data_before);
    return absl::DataLossError(absl::StrFormat("server sent %s with %d ids and %d labels", what, n, m));
  }
  return Known(*to, before, n, vertices, what);
}

// A compact block's n vertices into `positions` (and `grid`, when not null and it has grid
// points); positions through `transform` when it has grid points alone.
template <typename Block>
absl::Status DecodeVertices(const Block& b, const char* what, const std::optional<GridTransform>& transform,
                            Vec3* positions, GridPoint* grid) {
  const size_t n = static_cast<size_t>(b.count());
  const bool has_positions = !b.packed_positions().empty();
  const GridPoint* g = nullptr;
  if (!b.packed_grid().empty() && (grid != nullptr || !has_positions)) {
    // Grid points not kept go through the thread's scratch (touched once per thread).
    thread_local Buffer<GridPoint> scratch;
    GridPoint* to = grid;
    if (to == nullptr) {
      ResizeScratch(&scratch, n);
      to = scratch.data();
    }
    if (absl::Status s = UnpackGridPoints(b.packed_grid(), n, what, to); !s.ok()) return s;
    g = to;
  }
  if (has_positions) return UnpackPositions(b.packed_positions(), n, what, positions);
  for (size_t i = 0; i < n; ++i) positions[i] = (*transform)(g[i]);
  return absl::OkStatus();
}

// A compact block's elements into `to` and `to_data`, each using vertices below `vertices`
// (those sent before it).
template <size_t N, typename Data>
absl::Status DecodeElements(int64_t count, const std::string& packed_ids, const std::string& packed_data,
                            size_t vertices, const char* what, std::array<int32_t, N>* to, Data* to_data) {
  constexpr size_t kWidth = sizeof(Data) / sizeof(int32_t);
  const size_t n = static_cast<size_t>(count);
  uint32_t max_id = 0;
  if (absl::Status s = UnpackElementIds(packed_ids, n, N, what, to->data(), &max_id); !s.ok()) return s;
  if (absl::Status s = UnpackLabels(packed_data, n, kWidth, what, reinterpret_cast<int32_t*>(to_data)); !s.ok()) {
    return s;
  }
  // Ids checked in the decoding pass; a scan only to name the offending one.
  if (n == 0 || max_id < vertices) return absl::OkStatus();
  for (size_t i = 0; i < n; ++i) {
    for (int32_t id : to[i]) {
      if (id < 0 || static_cast<size_t>(id) >= vertices) {
        return absl::DataLossError(absl::StrFormat("server sent %s using vertex %d before sending it", what, id));
      }
    }
  }
  return absl::OkStatus();
}

// Items in a compact block (its count, checked by Claim).
size_t BlockCount(const v1::MeshResponse& r) {
  switch (r.kind_case()) {
    case v1::MeshResponse::kSurfaceVertices:
      return static_cast<size_t>(r.surface_vertices().count());
    case v1::MeshResponse::kVolumeVertices:
      return static_cast<size_t>(r.volume_vertices().count());
    case v1::MeshResponse::kSurfaceTriangles:
      return static_cast<size_t>(r.surface_triangles().count());
    case v1::MeshResponse::kVolumeCells:
      return static_cast<size_t>(r.volume_cells().count());
    case v1::MeshResponse::kVolumeFaces:
      return static_cast<size_t>(r.volume_faces().count());
    default:
      return 0;
  }
}

// Touches the whole pages inside [data, data + bytes) (see PrefaultInParallel).
void PrefaultRange(void* data, size_t bytes) {
  if (bytes >= (size_t{64} << 10)) PrefaultInParallel(1, {{data, bytes}});
}

// Whether a mesh block is compact (packed arrays, a count).
bool IsCompact(const v1::MeshResponse& r) {
  switch (r.kind_case()) {
    case v1::MeshResponse::kSurfaceVertices:
      return r.surface_vertices().count() != 0 || !r.surface_vertices().packed_grid().empty() ||
             !r.surface_vertices().packed_positions().empty();
    case v1::MeshResponse::kVolumeVertices:
      return r.volume_vertices().count() != 0 || !r.volume_vertices().packed_grid().empty() ||
             !r.volume_vertices().packed_positions().empty();
    case v1::MeshResponse::kSurfaceTriangles:
      return r.surface_triangles().count() != 0 || !r.surface_triangles().packed_vertices().empty();
    case v1::MeshResponse::kVolumeCells:
      return r.volume_cells().count() != 0 || !r.volume_cells().packed_vertices().empty();
    case v1::MeshResponse::kVolumeFaces:
      return r.volume_faces().count() != 0 || !r.volume_faces().packed_vertices().empty();
    default:
      return false;
  }
}

// Checks a compact block's place: it starts at `*have` items and holds count > 0; advances
// `*have`. DataLoss otherwise.
absl::Status Claim(int64_t first, int64_t count, const char* what, size_t* have, size_t* at) {
  if (absl::Status s = InOrder(first, *have, what); !s.ok()) return s;
  if (count <= 0 || count > (int64_t{1} << 31)) {
    return absl::DataLossError(absl::StrFormat("server sent %s with a count of %d", what, count));
  }
  *at = *have;
  *have += static_cast<size_t>(count);
  return absl::OkStatus();
}

// A compact vertex block's arrays: positions, grid points or both; the same for every block of
// one mesh (`*grid`: -1 before the first block, else whether they carry grid points).
template <typename Block>
absl::Status CheckVertexArrays(const Block& b, const char* what, bool have_transform, int* grid) {
  const bool has_grid = !b.packed_grid().empty();
  if (!has_grid && b.packed_positions().empty()) {
    return absl::DataLossError(absl::StrFormat("server sent %s without positions", what));
  }
  if (*grid >= 0 && *grid != static_cast<int>(has_grid)) {
    return absl::DataLossError(absl::StrFormat("server sent %s with grid points in some blocks only", what));
  }
  *grid = has_grid;
  if (b.packed_positions().empty() && !have_transform) {
    return absl::InternalError(absl::StrFormat("%s came as grid points, and the client has no map for them", what));
  }
  const size_t n = b.count() > 0 ? static_cast<size_t>(b.count()) : 0;
  if (has_grid) MMT_RETURN_IF_ERROR(CheckPacked(b.packed_grid(), n, sizeof(GridPoint), what));
  if (!b.packed_positions().empty()) MMT_RETURN_IF_ERROR(CheckPacked(b.packed_positions(), n, sizeof(Vec3), what));
  return absl::OkStatus();
}

// A compact element block's arrays: `width` ids and `data_width` values per element.
absl::Status CheckElementArrays(int64_t count, const std::string& ids, const std::string& data, size_t width,
                                size_t data_width, const char* what) {
  const size_t n = count > 0 ? static_cast<size_t>(count) : 0;
  MMT_RETURN_IF_ERROR(CheckPacked(ids, n, width * sizeof(int32_t), what));
  return CheckPacked(data, n, data_width * sizeof(int32_t), what);
}

}  // namespace

absl::Status MeshAssembler::Add(v1::MeshResponse r) {
  if (r.kind_case() == v1::MeshResponse::kProgress || r.kind_case() == v1::MeshResponse::kSummary ||
      r.kind_case() == v1::MeshResponse::KIND_NOT_SET) {
    return absl::OkStatus();  // not mesh
  }
  const Mode mode = IsCompact(r) ? Mode::kCompact : Mode::kPlain;
  if (mode_ != Mode::kUnknown && mode != mode_) {
    return absl::DataLossError("server sent plain and compact mesh blocks in one call");
  }
  mode_ = mode;
  if (mode == Mode::kPlain) return AddPlain(r);
  return AddCompact(std::move(r));
}

absl::Status MeshAssembler::AddCompact(v1::MeshResponse r) {
  Pending p;
  switch (r.kind_case()) {
    case v1::MeshResponse::kSurfaceVertices: {
      const auto& b = r.surface_vertices();
      Counts& c = surface_counts_[b.level()];
      surfaces_[b.level()];
      MMT_RETURN_IF_ERROR(CheckVertexArrays(b, "surface vertices", transform_.has_value(), &c.grid));
      MMT_RETURN_IF_ERROR(Claim(b.first_vertex(), b.count(), "surface vertices", &c.vertices, &p.at));
      break;
    }
    case v1::MeshResponse::kSurfaceTriangles: {
      const auto& b = r.surface_triangles();
      Counts& c = surface_counts_[b.level()];
      surfaces_[b.level()];
      p.vertices = c.vertices;
      MMT_RETURN_IF_ERROR(Claim(b.first_triangle(), b.count(), "surface triangles", &c.elements[0], &p.at));
      MMT_RETURN_IF_ERROR(
          CheckElementArrays(b.count(), b.packed_vertices(), b.packed_labels(), 3, 2, "surface triangles"));
      break;
    }
    case v1::MeshResponse::kVolumeVertices: {
      const auto& b = r.volume_vertices();
      Counts& c = volume_counts_[b.level()];
      volumes_[b.level()];
      MMT_RETURN_IF_ERROR(CheckVertexArrays(b, "volume vertices", transform_.has_value(), &c.grid));
      MMT_RETURN_IF_ERROR(
          Claim(b.first_vertex(), b.count(), "volume vertices", &c.vertices, &p.at));
      break;
    }
    case v1::MeshResponse::kVolumeCells: {
      const auto& b = r.volume_cells();
      Counts& volume_counts = volume_counts_[b.level()];
      volumes_[b.level()];
      p.vertices = volume_counts.vertices;
      switch (b.type()) {
        case v1::CELL_TYPE_TETRAHEDRON:
        case v1::CELL_TYPE_PYRAMID:
        case v1::CELL_TYPE_PRISM:
          MMT_RETURN_IF_ERROR(Claim(b.first_cell(), b.count(), "cells",
                                    &volume_counts.elements[b.type() - 1], &p.at));
          MMT_RETURN_IF_ERROR(CheckElementArrays(b.count(), b.packed_vertices(), b.packed_regions(),
                                                 b.type() == v1::CELL_TYPE_TETRAHEDRON ? 4
                                                 : b.type() == v1::CELL_TYPE_PYRAMID   ? 5
                                                                                       : 6,
                                                 1, "cells"));
          break;
        default:
          return absl::DataLossError("server sent cells of an unknown type");
      }
      break;
    }
    case v1::MeshResponse::kVolumeFaces: {
      const auto& b = r.volume_faces();
      Counts& volume_counts = volume_counts_[b.level()];
      volumes_[b.level()];
      p.vertices = volume_counts.vertices;
      MMT_RETURN_IF_ERROR(Claim(b.first_face(), b.count(),
                                b.quads() ? "face quads" : "face triangles",
                                &volume_counts.elements[b.quads() ? 4 : 3], &p.at));
      MMT_RETURN_IF_ERROR(CheckElementArrays(b.count(), b.packed_vertices(), b.packed_labels(), b.quads() ? 4 : 3, 2,
                                             "faces"));
      break;
    }
    default:
      return absl::OkStatus();
  }
  p.block = std::move(r);
  if (!decoders_.empty()) {
    // Within the reservation: sized now (no reallocation, no touch) and decoded as it comes.
    const size_t end = p.at + BlockCount(p.block);
    bool fits = true;
    Arrays(p.block, [&](auto& a, auto* b) {
      fits = a.capacity() >= end && (b == nullptr || b->capacity() >= end);
    });
    if (fits) {
      Arrays(p.block, [&](auto& a, auto* b) {
        if (a.size() < end) a.resize(end);
        if (b != nullptr && b->size() < end) b->resize(end);
      });
      Bind(&p);
      {
        std::lock_guard<std::mutex> lock(queue_mu_);
        p.sequence = queued_++;
        queue_.push_back(std::move(p));
      }
      queue_cv_.notify_one();
      return absl::OkStatus();
    }
  }
  pending_.push_back(std::move(p));
  return absl::OkStatus();
}

template <typename F>
void MeshAssembler::Arrays(const v1::MeshResponse& r, F&& f) {
  auto vertices = [&](Buffer<Vec3>& positions, Buffer<GridPoint>& grid, const Counts& c) {
    f(positions, c.grid == 1 && keep_grid_ ? &grid : static_cast<Buffer<GridPoint>*>(nullptr));
  };
  switch (r.kind_case()) {
    case v1::MeshResponse::kSurfaceVertices: {
      InterfaceMesh& m = surfaces_[r.surface_vertices().level()];
      vertices(m.positions, m.grid, surface_counts_[r.surface_vertices().level()]);
      break;
    }
    case v1::MeshResponse::kSurfaceTriangles: {
      InterfaceMesh& m = surfaces_[r.surface_triangles().level()];
      f(m.triangles, &m.labels);
      break;
    }
    case v1::MeshResponse::kVolumeVertices: {
      const int32_t level = r.volume_vertices().level();
      VolumeMesh& v = volumes_[level];
      vertices(v.positions, v.grid, volume_counts_[level]);
      break;
    }
    case v1::MeshResponse::kVolumeCells: {
      VolumeMesh& v = volumes_[r.volume_cells().level()];
      switch (r.volume_cells().type()) {
        case v1::CELL_TYPE_TETRAHEDRON:
          f(v.tets, &v.tet_regions);
          break;
        case v1::CELL_TYPE_PYRAMID:
          f(v.pyramids, &v.pyramid_regions);
          break;
        default:
          f(v.prisms, &v.prism_regions);
          break;
      }
      break;
    }
    case v1::MeshResponse::kVolumeFaces: {
      VolumeMesh& v = volumes_[r.volume_faces().level()];
      if (r.volume_faces().quads()) {
        f(v.face_quads, &v.face_quad_labels);
      } else {
        f(v.face_triangles, &v.face_triangle_labels);
      }
      break;
    }
    default:
      break;
  }
}

void MeshAssembler::Bind(Pending* p) {
  Arrays(p->block, [&](auto& a, auto* b) {
    p->to[0] = a.data() + p->at;
    p->to[1] = b == nullptr ? nullptr : static_cast<void*>(b->data() + p->at);
    p->bytes[0] = BlockCount(p->block) * sizeof(a[0]);
    p->bytes[1] = b == nullptr ? 0 : BlockCount(p->block) * sizeof((*b)[0]);
  });
}

absl::Status MeshAssembler::Decode(const Pending& p) {
  const v1::MeshResponse& r = p.block;
  switch (r.kind_case()) {
    case v1::MeshResponse::kSurfaceVertices:
      return DecodeVertices(r.surface_vertices(), "surface vertices", transform_, static_cast<Vec3*>(p.to[0]),
                            static_cast<GridPoint*>(p.to[1]));
    case v1::MeshResponse::kSurfaceTriangles: {
      const auto& b = r.surface_triangles();
      return DecodeElements(b.count(), b.packed_vertices(), b.packed_labels(), p.vertices, "triangles",
                            static_cast<Triangle*>(p.to[0]), static_cast<LabelPair*>(p.to[1]));
    }
    case v1::MeshResponse::kVolumeVertices:
      return DecodeVertices(r.volume_vertices(), "volume vertices", transform_, static_cast<Vec3*>(p.to[0]),
                            static_cast<GridPoint*>(p.to[1]));
    case v1::MeshResponse::kVolumeCells: {
      const auto& b = r.volume_cells();
      switch (b.type()) {
        case v1::CELL_TYPE_TETRAHEDRON:
          return DecodeElements(b.count(), b.packed_vertices(), b.packed_regions(), p.vertices, "tetrahedra",
                                static_cast<Tetrahedron*>(p.to[0]), static_cast<int32_t*>(p.to[1]));
        case v1::CELL_TYPE_PYRAMID:
          return DecodeElements(b.count(), b.packed_vertices(), b.packed_regions(), p.vertices, "pyramids",
                                static_cast<Pyramid*>(p.to[0]), static_cast<int32_t*>(p.to[1]));
        default:
          return DecodeElements(b.count(), b.packed_vertices(), b.packed_regions(), p.vertices, "prisms",
                                static_cast<Prism*>(p.to[0]), static_cast<int32_t*>(p.to[1]));
      }
    }
    case v1::MeshResponse::kVolumeFaces: {
      const auto& b = r.volume_faces();
      if (b.quads()) {
        return DecodeElements(b.count(), b.packed_vertices(), b.packed_labels(), p.vertices, "face quads",
                              static_cast<std::array<int32_t, 4>*>(p.to[0]), static_cast<LabelPair*>(p.to[1]));
      }
      return DecodeElements(b.count(), b.packed_vertices(), b.packed_labels(), p.vertices, "face triangles",
                            static_cast<Triangle*>(p.to[0]), static_cast<LabelPair*>(p.to[1]));
    }
    default:
      return absl::OkStatus();
  }
}

void MeshAssembler::ReserveFor(int64_t voxels, bool surface, bool volume, int decoders) {
  if (voxels <= 0 || !decoders_.empty()) return;
  // Items per voxel reserved (address space only: untouched pages cost no memory), well above
  // what labelled images give (the 256 mouse: 0.14 surface vertices, 0.28 triangles, 0.5 volume
  // vertices, 2.1-5.6 cells per voxel); each array at most a quarter of the machine's memory.
  const size_t cap = static_cast<size_t>(sysconf(_SC_PHYS_PAGES)) * static_cast<size_t>(sysconf(_SC_PAGESIZE)) / 4;
  const size_t v = static_cast<size_t>(voxels);
  auto reserve = [&](auto& a, size_t per_voxel) { a.reserve(std::min(per_voxel * v, cap / sizeof(a[0]))); };
  try {
    if (surface) {
      InterfaceMesh& m = surfaces_[0];
      reserve(m.positions, 1);
      if (keep_grid_) reserve(m.grid, 1);
      reserve(m.triangles, 2);
      reserve(m.labels, 2);
    }
    if (volume) {
      VolumeMesh& m = volumes_[0];  // the lattice volume mesh
      reserve(m.positions, 2);
      if (keep_grid_) reserve(m.grid, 2);
      reserve(m.tets, 8);
      reserve(m.tet_regions, 8);
      reserve(m.pyramids, 4);
      reserve(m.pyramid_regions, 4);
      reserve(m.prisms, 4);
      reserve(m.prism_regions, 4);
      reserve(m.face_triangles, 4);
      reserve(m.face_triangle_labels, 4);
      reserve(m.face_quads, 2);
      reserve(m.face_quad_labels, 2);
    }
  } catch (const std::bad_alloc&) {
    // No room for the reservation (strict overcommit): blocks wait for Finish, as without it.
    surfaces_.clear();
    volumes_.clear();
    return;
  }
  for (int i = 0; i < std::max(1, decoders); ++i) decoders_.emplace_back([this] { DecodeQueued(); });
}

void MeshAssembler::DecodeQueued() {
  for (;;) {
    Pending p;
    {
      std::unique_lock<std::mutex> lock(queue_mu_);
      queue_cv_.wait(lock, [&] { return closing_ || !queue_.empty(); });
      if (queue_.empty()) return;
      p = std::move(queue_.front());
      queue_.pop_front();
    }
    PrefaultRange(p.to[0], p.bytes[0]);
    PrefaultRange(p.to[1], p.bytes[1]);
    absl::Status s = Decode(p);
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(queue_mu_);
      if (queued_error_.ok() || p.sequence < queued_error_sequence_) {
        queued_error_ = s;
        queued_error_sequence_ = p.sequence;
      }
    }
  }
}

void MeshAssembler::StopDecoder() {
  if (decoders_.empty()) return;
  {
    std::lock_guard<std::mutex> lock(queue_mu_);
    closing_ = true;
  }
  queue_cv_.notify_all();
  for (std::thread& t : decoders_) t.join();
  decoders_.clear();
}

MeshAssembler::~MeshAssembler() { StopDecoder(); }

absl::Status MeshAssembler::Finish(int threads) {
  StopDecoder();  // the blocks decoded as they came
  if (pending_.empty()) return queued_error_;
  // Every array at its final size once: no growth, no copy; its pages touched in bulk before
  // the blocks are decoded into them (first-touch faults cost more than the decoding).
  std::vector<std::pair<void*, size_t>> fresh;
  for (auto& [level, c] : surface_counts_) {
    InterfaceMesh& m = surfaces_[level];
    m.positions.resize(c.vertices);
    if (c.grid == 1 && keep_grid_) m.grid.resize(c.vertices);
    m.triangles.resize(c.elements[0]);
    m.labels.resize(c.elements[0]);
    fresh.insert(fresh.end(),
                 {Region(m.positions), Region(m.grid), Region(m.triangles), Region(m.labels)});
  }
  for (auto& [level, c] : volume_counts_) {
    VolumeMesh& v = volumes_[level];
    v.positions.resize(c.vertices);
    if (c.grid == 1 && keep_grid_) v.grid.resize(c.vertices);
    v.tets.resize(c.elements[0]);
    v.tet_regions.resize(c.elements[0]);
    v.pyramids.resize(c.elements[1]);
    v.pyramid_regions.resize(c.elements[1]);
    v.prisms.resize(c.elements[2]);
    v.prism_regions.resize(c.elements[2]);
    v.face_triangles.resize(c.elements[3]);
    v.face_triangle_labels.resize(c.elements[3]);
    v.face_quads.resize(c.elements[4]);
    v.face_quad_labels.resize(c.elements[4]);
    fresh.insert(fresh.end(), {Region(v.positions), Region(v.grid), Region(v.tets),
                               Region(v.tet_regions), Region(v.pyramids), Region(v.pyramid_regions),
                               Region(v.prisms), Region(v.prism_regions), Region(v.face_triangles),
                               Region(v.face_triangle_labels), Region(v.face_quads),
                               Region(v.face_quad_labels)});
  }
  PrefaultInParallel(std::max(1, threads), fresh);
  for (Pending& p : pending_) Bind(&p);
  // Blocks write disjoint ranges; each thread takes the next block, and frees it once decoded.
  std::atomic<size_t> next{0};
  std::mutex mu;
  absl::Status first_error = queued_error_;
  auto work = [&] {
    for (size_t i = next++; i < pending_.size(); i = next++) {
      absl::Status s = Decode(pending_[i]);
      pending_[i].block.Clear();
      if (!s.ok()) {
        std::lock_guard<std::mutex> lock(mu);
        if (first_error.ok()) first_error = s;
      }
    }
  };
  const size_t n = std::min<size_t>(pending_.size(), static_cast<size_t>(std::max(1, threads)));
  std::vector<std::thread> helpers;
  for (size_t t = 1; t < n; ++t) helpers.emplace_back(work);
  work();
  for (std::thread& t : helpers) t.join();
  pending_.clear();
  pending_.shrink_to_fit();
  return first_error;
}

absl::Status MeshAssembler::AddPlain(const v1::MeshResponse& r) {
  switch (r.kind_case()) {
    case v1::MeshResponse::kSurfaceVertices: {
      const auto& b = r.surface_vertices();
      InterfaceMesh& m = surfaces_[b.level()];
      if (absl::Status s = InOrder(b.first_vertex(), m.num_vertices(), "surface vertices"); !s.ok()) return s;
      return AppendVertices(b, "surface vertices", &m.positions, &m.grid);
    }
    case v1::MeshResponse::kSurfaceTriangles: {
      const auto& b = r.surface_triangles();
      InterfaceMesh& m = surfaces_[b.level()];
      if (absl::Status s = InOrder(b.first_triangle(), m.num_triangles(), "surface triangles"); !s.ok()) return s;
      return AppendElements(b.vertices(), b.labels(), m.num_vertices(), "triangles", &m.triangles, &m.labels);
    }
    case v1::MeshResponse::kVolumeVertices: {
      const auto& b = r.volume_vertices();
      VolumeMesh& v = volumes_[b.level()];
      if (absl::Status s = InOrder(b.first_vertex(), v.num_vertices(), "volume vertices"); !s.ok())
        return s;
      return AppendVertices(b, "volume vertices", &v.positions, &v.grid);
    }
    case v1::MeshResponse::kVolumeCells: {
      const auto& b = r.volume_cells();
      VolumeMesh& v = volumes_[b.level()];
      switch (b.type()) {
        case v1::CELL_TYPE_TETRAHEDRON:
          if (absl::Status s = InOrder(b.first_cell(), v.tets.size(), "tetrahedra"); !s.ok()) return s;
          return AppendElements(b.vertices(), b.regions(), v.num_vertices(), "tetrahedra", &v.tets, &v.tet_regions);
        case v1::CELL_TYPE_PYRAMID:
          if (absl::Status s = InOrder(b.first_cell(), v.pyramids.size(), "pyramids"); !s.ok()) return s;
          return AppendElements(b.vertices(), b.regions(), v.num_vertices(), "pyramids", &v.pyramids,
                                &v.pyramid_regions);
        case v1::CELL_TYPE_PRISM:
          if (absl::Status s = InOrder(b.first_cell(), v.prisms.size(), "prisms"); !s.ok()) return s;
          return AppendElements(b.vertices(), b.regions(), v.num_vertices(), "prisms", &v.prisms, &v.prism_regions);
        default:
          return absl::DataLossError("server sent cells of an unknown type");
      }
    }
    case v1::MeshResponse::kVolumeFaces: {
      const auto& b = r.volume_faces();
      VolumeMesh& v = volumes_[b.level()];
      if (b.quads()) {
        if (absl::Status s = InOrder(b.first_face(), v.face_quads.size(), "face quads"); !s.ok()) return s;
        return AppendElements(b.vertices(), b.labels(), v.num_vertices(), "face quads", &v.face_quads,
                              &v.face_quad_labels);
      }
      if (absl::Status s = InOrder(b.first_face(), v.face_triangles.size(), "face triangles"); !s.ok()) return s;
      return AppendElements(b.vertices(), b.labels(), v.num_vertices(), "face triangles", &v.face_triangles,
                            &v.face_triangle_labels);
    }
    default:
      return absl::OkStatus();
  }
}

}  // namespace mmt
