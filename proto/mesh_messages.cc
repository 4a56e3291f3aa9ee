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

template <typename T>
absl::Status Unpack(const std::string& bytes, size_t per_item, const char* what, std::vector<T>* out) {
  if (bytes.size() % (per_item * sizeof(T)) != 0) {
    return absl::DataLossError(absl::StrFormat("server sent %s of %d bytes, not whole items", what,
                                               bytes.size()));
  }
  out->resize(bytes.size() / sizeof(T));
  std::memcpy(out->data(), bytes.data(), bytes.size());
  return absl::OkStatus();
}

absl::Status InOrder(int64_t first, size_t have, const char* what) {
  if (first != static_cast<int64_t>(have)) {
    return absl::DataLossError(
        absl::StrFormat("server sent %s from %d, expected %d", what, first, have));
  }
  return absl::OkStatus();
}

absl::Status Known(const std::vector<int32_t>& ids, size_t vertices, const char* what) {
  for (int32_t id : ids) {
    if (id < 0 || static_cast<size_t>(id) >= vertices) {
      return absl::DataLossError(
          absl::StrFormat("server sent %s using vertex %d before sending it", what, id));
    }
  }
  return absl::OkStatus();
}

template <typename T, size_t N>
void AppendArrays(Buffer<std::array<T, N>>* to, const std::vector<T>& flat) {
  const size_t n = flat.size() / N;
  const size_t at = to->size();
  to->resize(at + n);
  std::memcpy(to->data() + at, flat.data(), flat.size() * sizeof(T));
}

template <typename T>
void AppendFlat(Buffer<T>* to, const std::vector<T>& flat) {
  to->insert(to->end(), flat.begin(), flat.end());
}

}  // namespace

size_t MeshEncoder::PerMessage(size_t item_bytes) const {
  const size_t room = max_bytes_ > kMessageOverhead ? max_bytes_ - kMessageOverhead : 1;
  return std::max<size_t>(1, room / item_bytes);
}

absl::Status MeshEncoder::Vertices(bool surface, int32_t level, int64_t first, const Vec3* p,
                                   size_t n) {
  const size_t per = PerMessage(sizeof(Vec3));
  for (size_t i = 0; i < n; i += per) {
    const size_t m = std::min(per, n - i);
    v1::MeshResponse r;
    if (surface) {
      v1::SurfaceVertices* v = r.mutable_surface_vertices();
      v->set_level(level);
      v->set_first_vertex(first + static_cast<int64_t>(i));
      v->set_positions(Bytes(p + i, m));
    } else {
      v1::VolumeVertices* v = r.mutable_volume_vertices();
      v->set_first_vertex(first + static_cast<int64_t>(i));
      v->set_positions(Bytes(p + i, m));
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
  if (absl::Status s = Vertices(true, level, 0, m.positions.data(), m.num_vertices()); !s.ok()) return s;
  return Triangles(level, 0, m.triangles.data(), m.labels.data(), m.num_triangles());
}

absl::Status MeshEncoder::Volume(const VolumeMesh& m) {
  if (absl::Status s = Vertices(false, 0, 0, m.positions.data(), m.num_vertices()); !s.ok()) return s;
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

absl::Status MeshEncoder::SurfaceChunk(const mmt::SurfaceChunk& c, const GridTransform& transform) {
  const SlabVertices& v = c.vertices;
  positions_.resize(v.num_new());
  for (size_t n = 0; n < v.num_new(); ++n) positions_[n] = transform(v.New(n));
  if (absl::Status s = Vertices(true, 0, v.first_vertex, positions_.data(), positions_.size()); !s.ok()) {
    return s;
  }
  std::vector<Triangle> global(c.triangles.size());
  for (size_t t = 0; t < c.triangles.size(); ++t) global[t] = c.GlobalTriangle(t);
  return Triangles(0, c.first_triangle, global.data(), c.labels.data(), global.size());
}

absl::Status MeshEncoder::VolumeChunk(const mmt::VolumeChunk& c, const GridTransform& transform) {
  const SlabVertices& v = c.vertices;
  positions_.resize(v.num_new());
  for (size_t n = 0; n < v.num_new(); ++n) positions_[n] = transform(v.New(n));
  if (absl::Status s = Vertices(false, 0, v.first_vertex, positions_.data(), positions_.size()); !s.ok()) {
    return s;
  }
  auto global = [&](const auto& refs) {
    using Array = typename std::decay_t<decltype(refs)>::value_type;
    std::vector<Array> out(refs.size());
    for (size_t i = 0; i < refs.size(); ++i) out[i] = v.Global(refs[i]);
    return out;
  };
  const auto tets = global(c.tets);
  if (absl::Status s = Cells(v1::CELL_TYPE_TETRAHEDRON, c.first_tet, tets.data(), c.tet_regions.data(), tets.size());
      !s.ok()) {
    return s;
  }
  const auto pyramids = global(c.pyramids);
  if (absl::Status s = Cells(v1::CELL_TYPE_PYRAMID, c.first_pyramid, pyramids.data(),
                             c.pyramid_regions.data(), pyramids.size());
      !s.ok()) {
    return s;
  }
  const auto prisms = global(c.prisms);
  if (absl::Status s = Cells(v1::CELL_TYPE_PRISM, c.first_prism, prisms.data(), c.prism_regions.data(),
                             prisms.size());
      !s.ok()) {
    return s;
  }
  const auto faces = global(c.face_triangles);
  if (absl::Status s = Faces(c.first_face_triangle, faces.data(), c.face_triangle_labels.data(), faces.size());
      !s.ok()) {
    return s;
  }
  const auto quads = global(c.face_quads);
  return Faces(c.first_face_quad, quads.data(), c.face_quad_labels.data(), quads.size());
}

absl::Status MeshAssembler::Add(const v1::MeshResponse& r) {
  std::vector<double> reals;
  std::vector<int32_t> ids, more;
  switch (r.kind_case()) {
    case v1::MeshResponse::kSurfaceVertices: {
      const auto& b = r.surface_vertices();
      InterfaceMesh& m = surfaces_[b.level()];
      if (absl::Status s = InOrder(b.first_vertex(), m.num_vertices(), "surface vertices"); !s.ok()) return s;
      if (absl::Status s = Unpack(b.positions(), 3, "surface vertices", &reals); !s.ok()) return s;
      AppendArrays(&m.positions, reals);
      return absl::OkStatus();
    }
    case v1::MeshResponse::kSurfaceTriangles: {
      const auto& b = r.surface_triangles();
      InterfaceMesh& m = surfaces_[b.level()];
      if (absl::Status s = InOrder(b.first_triangle(), m.num_triangles(), "surface triangles"); !s.ok()) return s;
      if (absl::Status s = Unpack(b.vertices(), 3, "surface triangles", &ids); !s.ok()) return s;
      if (absl::Status s = Unpack(b.labels(), 2, "triangle labels", &more); !s.ok()) return s;
      if (more.size() / 2 != ids.size() / 3) return absl::DataLossError("server sent triangles and labels that differ in number");
      if (absl::Status s = Known(ids, m.num_vertices(), "a triangle"); !s.ok()) return s;
      AppendArrays(&m.triangles, ids);
      AppendArrays(&m.labels, more);
      return absl::OkStatus();
    }
    case v1::MeshResponse::kVolumeVertices: {
      const auto& b = r.volume_vertices();
      if (absl::Status s = InOrder(b.first_vertex(), volume_.num_vertices(), "volume vertices"); !s.ok()) return s;
      if (absl::Status s = Unpack(b.positions(), 3, "volume vertices", &reals); !s.ok()) return s;
      AppendArrays(&volume_.positions, reals);
      return absl::OkStatus();
    }
    case v1::MeshResponse::kVolumeCells: {
      const auto& b = r.volume_cells();
      const size_t corners = b.type() == v1::CELL_TYPE_TETRAHEDRON ? 4
                             : b.type() == v1::CELL_TYPE_PYRAMID   ? 5
                             : b.type() == v1::CELL_TYPE_PRISM     ? 6
                                                                   : 0;
      if (corners == 0) return absl::DataLossError("server sent cells of an unknown type");
      const size_t have = corners == 4 ? volume_.tets.size() : corners == 5 ? volume_.pyramids.size()
                                                                            : volume_.prisms.size();
      if (absl::Status s = InOrder(b.first_cell(), have, "cells"); !s.ok()) return s;
      if (absl::Status s = Unpack(b.vertices(), corners, "cells", &ids); !s.ok()) return s;
      if (absl::Status s = Unpack(b.regions(), 1, "cell regions", &more); !s.ok()) return s;
      if (more.size() != ids.size() / corners) return absl::DataLossError("server sent cells and regions that differ in number");
      if (absl::Status s = Known(ids, volume_.num_vertices(), "a cell"); !s.ok()) return s;
      if (corners == 4) {
        AppendArrays(&volume_.tets, ids);
        AppendFlat(&volume_.tet_regions, more);
      } else if (corners == 5) {
        AppendArrays(&volume_.pyramids, ids);
        AppendFlat(&volume_.pyramid_regions, more);
      } else {
        AppendArrays(&volume_.prisms, ids);
        AppendFlat(&volume_.prism_regions, more);
      }
      return absl::OkStatus();
    }
    case v1::MeshResponse::kVolumeFaces: {
      const auto& b = r.volume_faces();
      const size_t corners = b.quads() ? 4 : 3;
      const size_t have = b.quads() ? volume_.face_quads.size() : volume_.face_triangles.size();
      if (absl::Status s = InOrder(b.first_face(), have, "faces"); !s.ok()) return s;
      if (absl::Status s = Unpack(b.vertices(), corners, "faces", &ids); !s.ok()) return s;
      if (absl::Status s = Unpack(b.labels(), 2, "face labels", &more); !s.ok()) return s;
      if (more.size() / 2 != ids.size() / corners) return absl::DataLossError("server sent faces and labels that differ in number");
      if (absl::Status s = Known(ids, volume_.num_vertices(), "a face"); !s.ok()) return s;
      if (b.quads()) {
        AppendArrays(&volume_.face_quads, ids);
        AppendArrays(&volume_.face_quad_labels, more);
      } else {
        AppendArrays(&volume_.face_triangles, ids);
        AppendArrays(&volume_.face_triangle_labels, more);
      }
      return absl::OkStatus();
    }
    default:
      return absl::OkStatus();  // progress and summary are not mesh
  }
}

}  // namespace mmt
