#include "proto/mesh_messages.h"

#include <bit>
#include <cstring>
#include <string>

#include "absl/strings/str_format.h"

namespace mmt {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the wire format is little-endian and is copied as is");

// Room for a block's tags, lengths and scalars.
constexpr size_t kMessageOverhead = 256;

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

size_t MeshEncoder::PerMessage(size_t item_bytes) const {
  const size_t room = max_bytes_ > kMessageOverhead ? max_bytes_ - kMessageOverhead : 1;
  return std::max<size_t>(1, room / item_bytes);
}

absl::Status MeshEncoder::Vertices(bool surface, int32_t level, int64_t first, const Vec3* p,
                                   const GridPoint* g, size_t n) {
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
  const size_t per = PerMessage(sizeof(std::array<int32_t, N>) + sizeof(int32_t));
  for (size_t i = 0; i < n; i += per) {
    const size_t m = std::min(per, n - i);
    v1::MeshResponse r;
    v1::VolumeCells* b = r.mutable_volume_cells();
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
  const size_t per = PerMessage(sizeof(std::array<int32_t, N>) + sizeof(LabelPair));
  for (size_t i = 0; i < n; i += per) {
    const size_t m = std::min(per, n - i);
    v1::MeshResponse r;
    v1::VolumeFaces* b = r.mutable_volume_faces();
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
  if (absl::Status s = Vertices(true, level, 0, m.positions.data(), m.grid.data(), m.num_vertices()); !s.ok()) {
    return s;
  }
  return Triangles(level, 0, m.triangles.data(), m.labels.data(), m.num_triangles());
}

absl::Status MeshEncoder::Volume(const VolumeMesh& m) {
  if (grid_points_ && m.grid.size() != m.num_vertices()) {
    return absl::InternalError("a volume mesh without grid points, which the call asks for");
  }
  if (absl::Status s = Vertices(false, 0, 0, m.positions.data(), m.grid.data(), m.num_vertices()); !s.ok()) {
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
  // In message-sized batches, so that a big slab costs no full copy.
  const size_t per_vertex = PerMessage(sizeof(Vec3) + (grid_points_ ? sizeof(GridPoint) : 0));
  for (size_t n = 0; n < v.num_new(); n += per_vertex) {
    const size_t m = std::min(per_vertex, v.num_new() - n);
    positions_.resize(m);
    grid_.resize(m);
    for (size_t i = 0; i < m; ++i) {
      grid_[i] = v.New(n + i);
      positions_[i] = transform(grid_[i]);
    }
    if (absl::Status s = Vertices(surface, 0, v.first_new() + static_cast<int64_t>(n), positions_.data(),
                                  grid_.data(), m);
        !s.ok()) {
      return s;
    }
  }
  return absl::OkStatus();
}

absl::Status MeshEncoder::SurfaceChunk(const mmt::SurfaceChunk& c, const GridTransform& transform) {
  if (absl::Status s = ChunkVertices(true, c.vertices, transform); !s.ok()) return s;
  const size_t per_triangle = PerMessage(sizeof(Triangle) + sizeof(LabelPair));
  std::vector<Triangle> global;
  for (size_t n = 0; n < c.triangles.size(); n += per_triangle) {
    const size_t m = std::min(per_triangle, c.triangles.size() - n);
    global.resize(m);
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
  const SlabVertices& v = c.vertices;
  if (absl::Status s = ChunkVertices(false, v, transform); !s.ok()) return s;
  // Cells and faces of one kind, globalised a message at a time; `send` encodes a batch.
  auto batches = [&](const auto& refs, int64_t first, size_t item_bytes, auto&& send) -> absl::Status {
    using Array = typename std::decay_t<decltype(refs)>::value_type;
    const size_t per = PerMessage(item_bytes);
    std::vector<Array> global;
    for (size_t n = 0; n < refs.size(); n += per) {
      const size_t m = std::min(per, refs.size() - n);
      global.resize(m);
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

// Appends `bytes` (whole items of `per_item` values of T) to `to`, an array of such items or
// of T; DataLoss when they do not divide evenly. Returns the items appended, through `items`.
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

// A vertex block's positions, and its grid points when it has them (every block of a mesh, or
// none).
template <typename Block>
absl::Status AppendVertices(const Block& b, const char* what, Buffer<Vec3>* positions,
                            Buffer<GridPoint>* grid) {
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

// The vertex ids of the last `items` entries of `to` all below `vertices`.
template <size_t N>
absl::Status Known(const Buffer<std::array<int32_t, N>>& to, size_t items, size_t vertices, const char* what) {
  for (size_t i = to.size() - items; i < to.size(); ++i) {
    for (int32_t id : to[i]) {
      if (id < 0 || static_cast<size_t>(id) >= vertices) {
        return absl::DataLossError(
            absl::StrFormat("server sent %s using vertex %d before sending it", what, id));
      }
    }
  }
  return absl::OkStatus();
}

// A block of items and their per-item data (labels or regions), appended together.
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
  return Known(*to, n, vertices, what);
}

}  // namespace

absl::Status MeshAssembler::Add(const v1::MeshResponse& r) {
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
      if (absl::Status s = InOrder(b.first_vertex(), volume_.num_vertices(), "volume vertices"); !s.ok()) return s;
      return AppendVertices(b, "volume vertices", &volume_.positions, &volume_.grid);
    }
    case v1::MeshResponse::kVolumeCells: {
      const auto& b = r.volume_cells();
      VolumeMesh& v = volume_;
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
      VolumeMesh& v = volume_;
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
      return absl::OkStatus();  // progress and summary are not mesh
  }
}

}  // namespace mmt
