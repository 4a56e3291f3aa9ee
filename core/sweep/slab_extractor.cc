#include "core/sweep/slab_extractor.h"

#include <algorithm>
#include <cstring>
#include <utility>

#include "core/sweep/cube_decomposition.h"
#include "core/sweep/cube_table.h"

namespace mmt {
namespace {

// Distinct positions a vertex can take on a horizontal grid plane within one grid column, in
// twelfths (x, y): node, x and y edge midpoints, square-diagonal midpoint, and the centroids of
// the square's two triangles for either diagonal. PlaneKey = (column_y * nx + column_x) * 8 + slot.
constexpr int kPlaneSlots = 8;
constexpr int kPlanePositions[kPlaneSlots][2] = {{0, 0}, {6, 0}, {0, 6}, {6, 6},
                                                 {4, 4}, {8, 8}, {8, 4}, {4, 8}};

}  // namespace

// How a cube-local code's vertex is found again by the other cubes of the slab: grid column
// (i + dx, j + dy) holds it at `slot`, one per distinct position on the column's shared
// surfaces (bottom and top plane, x = i and y = j walls). Interior codes have slot -1.
struct CodeSlot {
  int8_t dx = 0, dy = 0;
  int16_t slot = -1;
  int8_t plane = 0;       // 0: bottom plane, 2: top plane, 1: neither
  int8_t plane_slot = 0;  // on a plane: index into kPlanePositions
  cube::Offset12 offset{0, 0, 0};
};

struct SlabCodeSlots {
  std::array<CodeSlot, cube::kNumCodes> code;
  int num_slots = 0;

  SlabCodeSlots() {
    std::vector<std::array<int, 3>> positions;
    for (int c = 0; c < cube::kNumCodes; ++c) {
      CodeSlot& cs = code[c];
      cs.offset = cube::CodeOffset(c);
      cs.plane = cs.offset.z == 0 ? 0 : cs.offset.z == 12 ? 2 : 1;
      if (cube::CodeIsInterior(c)) continue;
      cs.dx = cs.offset.x == 12;
      cs.dy = cs.offset.y == 12;
      const std::array<int, 3> rel = {cs.offset.x - 12 * cs.dx, cs.offset.y - 12 * cs.dy,
                                      cs.offset.z};
      auto it = std::find(positions.begin(), positions.end(), rel);
      if (it == positions.end()) {
        positions.push_back(rel);
        it = positions.end() - 1;
      }
      cs.slot = static_cast<int16_t>(it - positions.begin());
      for (int s = 0; s < kPlaneSlots; ++s) {
        if (kPlanePositions[s][0] == rel[0] && kPlanePositions[s][1] == rel[1]) {
          cs.plane_slot = static_cast<int8_t>(s);
        }
      }
    }
    num_slots = static_cast<int>(positions.size());
  }
};

namespace {

const SlabCodeSlots& Slots() {
  static const SlabCodeSlots* const table = new SlabCodeSlots();
  return *table;
}

template <typename T>
const T* As(const uint8_t* p) {
  return reinterpret_cast<const T*>(p);
}

// Vertex output policies. Chunk: into a SlabVertices, tagged references.
struct ChunkVertices {
  SlabVertices* v;
  int32_t Owned(const GridPoint& g) {
    v->owned.push_back(g);
    return static_cast<int32_t>((v->owned.size() - 1) << 2) | SlabVertices::kOwned;
  }
  int32_t Top(uint32_t key, const GridPoint& g) {
    v->top.push_back({key, g});
    return static_cast<int32_t>((v->top.size() - 1) << 2) | SlabVertices::kTop;
  }
  int32_t Bottom(uint32_t key) {
    v->bottom_keys.push_back(key);
    return static_cast<int32_t>((v->bottom_keys.size() - 1) << 2) | SlabVertices::kBottom;
  }
};

// In place: global ids (see VertexTarget).
struct DirectVertices {
  VertexTarget* t;
  int32_t Place(int64_t id, const GridPoint& g) {
    t->grid[id] = g;
    t->positions[id] = (*t->transform)(g);
    return static_cast<int32_t>(id);
  }
  int32_t Owned(const GridPoint& g) { return Place(t->first_vertex + t->owned++, g); }
  int32_t Top(uint32_t key, const GridPoint& g) {
    ++t->top_made;
    if (!t->top->Contains(key)) ++t->missing_plane_keys;
    return Place(t->top_first + t->top->Rank(key), g);
  }
  int32_t Bottom(uint32_t key) {
    ++t->bottom_used;
    if (!t->bottom->Contains(key)) ++t->missing_plane_keys;
    return static_cast<int32_t>(t->bottom_first + t->bottom->Rank(key));
  }
};

// Piece output policies.
struct ChunkTriangles {
  SurfaceChunk* c;
  void Add(const Triangle& t, const LabelPair& l) {
    c->triangles.push_back(t);
    c->labels.push_back(l);
  }
};

struct DirectTriangles {
  SurfaceTarget* t;
  void Add(const Triangle& tri, const LabelPair& l) {
    t->triangles[t->triangle_count] = tri;
    t->labels[t->triangle_count++] = l;
  }
};

struct ChunkCells {
  VolumeChunk* c;
  void Tet(const Tetrahedron& v, int32_t region) {
    c->tets.push_back(v);
    c->tet_regions.push_back(region);
  }
  void Pyramid(const mmt::Pyramid& v, int32_t region) {
    c->pyramids.push_back(v);
    c->pyramid_regions.push_back(region);
  }
  void Prism(const mmt::Prism& v, int32_t region) {
    c->prisms.push_back(v);
    c->prism_regions.push_back(region);
  }
  void FaceTriangle(const Triangle& v, const LabelPair& l) {
    c->face_triangles.push_back(v);
    c->face_triangle_labels.push_back(l);
  }
  void FaceQuad(const Quad& v, const LabelPair& l) {
    c->face_quads.push_back(v);
    c->face_quad_labels.push_back(l);
  }
};

struct DirectCells {
  VolumeTarget* t;
  void Tet(const Tetrahedron& v, int32_t region) {
    t->tets[t->made.tets] = v;
    t->tet_regions[t->made.tets++] = region;
  }
  void Pyramid(const mmt::Pyramid& v, int32_t region) {
    t->pyramids[t->made.pyramids] = v;
    t->pyramid_regions[t->made.pyramids++] = region;
  }
  void Prism(const mmt::Prism& v, int32_t region) {
    t->prisms[t->made.prisms] = v;
    t->prism_regions[t->made.prisms++] = region;
  }
  void FaceTriangle(const Triangle& v, const LabelPair& l) {
    t->face_triangles[t->made.face_triangles] = v;
    t->face_triangle_labels[t->made.face_triangles++] = l;
  }
  void FaceQuad(const Quad& v, const LabelPair& l) {
    t->face_quads[t->made.face_quads] = v;
    t->face_quad_labels[t->made.face_quads++] = l;
  }
};

// Canonical label pair of a piece whose normal points from class `inner` into `outer`; true
// when the piece must be reversed to keep that meaning.
bool CanonicalLabels(const int32_t* reps, uint8_t inner, uint8_t outer, LabelPair* labels) {
  const int32_t la = reps[inner];
  const int32_t lb = outer == cube::kOutsideClass ? kOutsideLabel : reps[outer];
  if (lb != kOutsideLabel && la > lb) {
    *labels = {lb, la};
    return true;
  }
  *labels = {la, lb};
  return false;
}

}  // namespace

size_t SlabExtractor::plane_keys() const {
  return static_cast<size_t>(dims_[0] * dims_[1] * kPlaneSlots);
}

SlabExtractor::SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type, bool flip,
                             const ExtractOptions& options)
    : dims_(dims),
      type_(type),
      flip_(flip),
      options_(options),
      table_(&cube::CubeTable::Get()),
      slots_(&Slots()) {
  const size_t n = static_cast<size_t>(dims[0]) * slots_->num_slots;
  if (options_.surface) {
    for (auto& r : surface_slots_.rows) r.assign(n, 0);
  }
  if (options_.volume) {
    for (auto& r : volume_slots_.rows) r.assign(n, 0);
  }
  mixed_.assign(static_cast<size_t>(dims[0]) + 8, 0);
}

void SlabExtractor::StartSlab(int64_t k) {
  k_ = k;
  j_ = 0;
  row_generation_ = {next_generation_, next_generation_ + 1};
  next_generation_ += 2;
  surface_slots_.generation = volume_slots_.generation = row_generation_;
}

void SlabExtractor::NextRow() {
  // Row j of grid columns is finished: its buffer becomes row j+2's, with a new generation.
  for (VertexSlots* s : {&surface_slots_, &volume_slots_}) std::swap(s->rows[0], s->rows[1]);
  row_generation_ = {row_generation_[1], next_generation_++};
  surface_slots_.generation = volume_slots_.generation = row_generation_;
  ++j_;
}

template <typename Visit>
void SlabExtractor::Dispatch(const uint8_t* lower, const uint8_t* upper, int64_t k,
                             bool uniform_cubes, Visit&& visit) {
  switch (type_) {
    case LabelType::kUint8:
      Sweep(As<uint8_t>(lower), As<uint8_t>(upper), k, uniform_cubes, visit);
      break;
    case LabelType::kUint16:
      Sweep(As<uint16_t>(lower), As<uint16_t>(upper), k, uniform_cubes, visit);
      break;
    case LabelType::kInt16:
      Sweep(As<int16_t>(lower), As<int16_t>(upper), k, uniform_cubes, visit);
      break;
    case LabelType::kInt32:
      Sweep(As<int32_t>(lower), As<int32_t>(upper), k, uniform_cubes, visit);
      break;
  }
}

template <typename VOut>
int32_t SlabExtractor::Resolve(VertexSlots& s, int code, int64_t i, VOut& vout) {
  const CodeSlot& cs = slots_->code[code];
  uint64_t* entry = nullptr;
  if (cs.slot >= 0) {
    entry = s.rows[cs.dy].data() + (i + cs.dx) * slots_->num_slots + cs.slot;
    if ((*entry >> 32) == s.generation[cs.dy]) return static_cast<int32_t>(static_cast<uint32_t>(*entry));
  }
  const GridPoint g = {static_cast<int32_t>(12 * i + cs.offset.x),
                       static_cast<int32_t>(12 * j_ + cs.offset.y),
                       static_cast<int32_t>(12 * k_ + cs.offset.z)};
  int32_t ref;
  if (cs.plane == 1 || (cs.plane == 0 && k_ == 0)) {
    ref = vout.Owned(g);
  } else {
    const uint32_t key = static_cast<uint32_t>(
        ((j_ + cs.dy) * dims_[0] + i + cs.dx) * kPlaneSlots + cs.plane_slot);
    ref = cs.plane == 2 ? vout.Top(key, g) : vout.Bottom(key);
  }
  if (entry != nullptr) *entry = (s.generation[cs.dy] << 32) | static_cast<uint32_t>(ref);
  return ref;
}

template <typename VOut, typename TOut>
void SlabExtractor::EmitSurface(int64_t i, int box_faces, const cube::TableEntry& e,
                                const int32_t* reps, VOut& vout, TOut& tout) {
  auto emit = [&](const cube::PieceRange& pieces) {
    int32_t* refs = surface_slots_.refs.data();
    for (uint8_t code : e.codes(pieces)) refs[code] = Resolve(surface_slots_, code, i, vout);
    for (const cube::SurfaceTri& t : e.tris(pieces)) {
      LabelPair labels;
      const bool reverse = CanonicalLabels(reps, t.inner, t.outer, &labels) != flip_;
      const int32_t a = refs[t.v[0]], b = refs[t.v[1]], c = refs[t.v[2]];
      tout.Add(reverse ? Triangle{a, c, b} : Triangle{a, b, c}, labels);
    }
  };
  if (e.surface.items.count > 0) emit(e.surface);
  while (box_faces != 0) {
    const int f = __builtin_ctz(box_faces);
    box_faces &= box_faces - 1;
    emit(e.box[f]);
  }
}

uint32_t SlabExtractor::ExcludedClasses(const cube::TableEntry& e, const int32_t* reps) const {
  uint32_t mask = 0;
  if (options_.excluded.empty()) return 0;
  for (int c = 0; c < e.num_classes; ++c) {
    if (options_.excluded.Contains(reps[c])) mask |= 1u << c;
  }
  return mask;
}

template <typename VOut, typename COut>
void SlabExtractor::EmitVolume(int64_t i, int box_faces, const cube::TableEntry& e,
                               const int32_t* reps, VOut& vout, COut& cout) {
  const uint32_t excluded = ExcludedClasses(e, reps);
  const uint32_t all = (1u << e.num_classes) - 1;
  if (excluded == all) return;
  int32_t* refs = volume_slots_.refs.data();
  const auto codes = e.codes(e.volume_codes);
  const auto classes = e.volume_code_classes();
  for (size_t n = 0; n < codes.size(); ++n) {
    if (classes[n] & ~excluded) refs[codes[n]] = Resolve(volume_slots_, codes[n], i, vout);
  }
  // Cells, positively oriented in physical space.
  for (const cube::VolumeCell& cell : e.cells(options_.pure_tets ? e.pure : e.mixed)) {
    if (excluded >> cell.cls & 1) continue;
    const auto& v = cell.v;
    const int32_t region = reps[cell.cls];
    switch (cell.type) {
      case cube::CellType::kTet:
        cout.Tet(flip_ ? Tetrahedron{refs[v[0]], refs[v[2]], refs[v[1]], refs[v[3]]}
                       : Tetrahedron{refs[v[0]], refs[v[1]], refs[v[2]], refs[v[3]]},
                 region);
        break;
      case cube::CellType::kPyramid:
        cout.Pyramid(flip_ ? Pyramid{refs[v[0]], refs[v[3]], refs[v[2]], refs[v[1]], refs[v[4]]}
                           : Pyramid{refs[v[0]], refs[v[1]], refs[v[2]], refs[v[3]], refs[v[4]]},
                     region);
        break;
      case cube::CellType::kPrism:
        cout.Prism(flip_ ? Prism{refs[v[0]], refs[v[2]], refs[v[1]], refs[v[3]], refs[v[5]], refs[v[4]]}
                         : Prism{refs[v[0]], refs[v[1]], refs[v[2]], refs[v[3]], refs[v[4]], refs[v[5]]},
                   region);
        break;
    }
  }
  // Faces between classes (unless both are left out) and on the box (unless left out).
  auto keep = [&](uint8_t inner, uint8_t outer) {
    const bool in_out = excluded >> inner & 1;
    const bool out_out = outer == cube::kOutsideClass || (excluded >> outer & 1);
    return !(in_out && out_out);
  };
  auto triangle = [&](const uint8_t* v, uint8_t inner, uint8_t outer) {
    LabelPair labels;
    const bool reverse = CanonicalLabels(reps, inner, outer, &labels) != flip_;
    cout.FaceTriangle(reverse ? Triangle{refs[v[0]], refs[v[2]], refs[v[1]]}
                              : Triangle{refs[v[0]], refs[v[1]], refs[v[2]]},
                      labels);
  };
  auto faces = [&](const cube::PieceRange& range) {
    if (options_.pure_tets) {
      for (const cube::SurfaceTri& t : e.tris(range)) {
        if (keep(t.inner, t.outer)) triangle(t.v.data(), t.inner, t.outer);
      }
      return;
    }
    for (const cube::CellFace& f : e.faces(range)) {
      if (!keep(f.inner, f.outer)) continue;
      if (f.n == 3) {
        triangle(f.v.data(), f.inner, f.outer);
      } else {
        LabelPair labels;
        const bool reverse = CanonicalLabels(reps, f.inner, f.outer, &labels) != flip_;
        const auto& v = f.v;
        cout.FaceQuad(reverse ? Quad{refs[v[0]], refs[v[3]], refs[v[2]], refs[v[1]]}
                              : Quad{refs[v[0]], refs[v[1]], refs[v[2]], refs[v[3]]},
                      labels);
      }
    }
  };
  faces(options_.pure_tets ? e.surface : e.mixed_interface);
  while (box_faces != 0) {
    const int f = __builtin_ctz(box_faces);
    box_faces &= box_faces - 1;
    faces(options_.pure_tets ? e.box[f] : e.mixed_box[f]);
  }
}

void SlabExtractor::ListOpenBottom(int64_t k, SlabVertices* v) const {
  v->open_bottom.resize(v->bottom_keys.size());
  for (size_t n = 0; n < v->bottom_keys.size(); ++n) {
    const uint32_t key = v->bottom_keys[n];
    const int64_t column = key / kPlaneSlots;
    const int slot = static_cast<int>(key % kPlaneSlots);
    v->open_bottom[v->bottom_rank[n]] = {
        static_cast<int32_t>(12 * (column % dims_[0]) + kPlanePositions[slot][0]),
        static_cast<int32_t>(12 * (column / dims_[0]) + kPlanePositions[slot][1]),
        static_cast<int32_t>(12 * k)};
  }
}

void SlabExtractor::Extract(const uint8_t* lower, const uint8_t* upper, int64_t k,
                            SurfaceChunk* surface, VolumeChunk* volume) {
  if (surface != nullptr) {
    surface->Clear();
    surface->slab = k;
  }
  if (volume != nullptr) {
    volume->Clear();
    volume->slab = k;
  }
  ChunkVertices sv{surface ? &surface->vertices : nullptr};
  ChunkVertices vv{volume ? &volume->vertices : nullptr};
  ChunkTriangles tout{surface};
  ChunkCells cout{volume};
  Dispatch(lower, upper, k, volume != nullptr,
           [&](int64_t i, int box_faces, int, const cube::TableEntry& e, const int32_t* reps) {
             if (surface != nullptr) EmitSurface(i, box_faces, e, reps, sv, tout);
             if (volume != nullptr) EmitVolume(i, box_faces, e, reps, vv, cout);
           });
}

void SlabExtractor::ExtractInPlace(const uint8_t* lower, const uint8_t* upper, int64_t k,
                                   SurfaceTarget* surface, VolumeTarget* volume) {
  DirectVertices sv{surface ? &surface->vertices : nullptr};
  DirectVertices vv{volume ? &volume->vertices : nullptr};
  DirectTriangles tout{surface};
  DirectCells cout{volume};
  Dispatch(lower, upper, k, volume != nullptr,
           [&](int64_t i, int box_faces, int, const cube::TableEntry& e, const int32_t* reps) {
             if (surface != nullptr) EmitSurface(i, box_faces, e, reps, sv, tout);
             if (volume != nullptr) EmitVolume(i, box_faces, e, reps, vv, cout);
           });
}

void SlabExtractor::Count(const uint8_t* lower, const uint8_t* upper, int64_t k,
                          SlabCounts* surface, SlabCounts* volume, std::vector<CubeVisit>* visits,
                          std::vector<uint32_t>* surface_top_keys,
                          std::vector<uint32_t>* volume_top_keys) {
  Dispatch(lower, upper, k, volume != nullptr,
           [&](int64_t i, int box_faces, int entry, const cube::TableEntry& e, const int32_t* reps) {
             if (surface != nullptr) {
               CountSurface(i, e, box_faces, surface, surface_top_keys);
               if (visits != nullptr) {
                 visits->push_back({static_cast<int32_t>(i), static_cast<int32_t>(j_),
                                    static_cast<uint16_t>(entry), static_cast<uint8_t>(box_faces)});
               }
             }
             if (volume != nullptr) CountVolume(i, e, box_faces, reps, volume, volume_top_keys);
           });
}

void SlabExtractor::CountSurface(int64_t i, const cube::TableEntry& e, int box_faces,
                                 SlabCounts* counts, std::vector<uint32_t>* top_keys) const {
  const bool last_x = i == dims_[0] - 2, last_y = j_ == dims_[1] - 2;
  auto top_key = [&](const CodeSlot& cs) {
    return static_cast<uint32_t>(((j_ + cs.dy) * dims_[0] + i + cs.dx) * kPlaneSlots +
                                 cs.plane_slot);
  };
  if (box_faces == 0 && !last_x && !last_y) {
    const auto& c = e.surface_own_column;
    counts->owned += c[1] + (k_ == 0 ? c[0] : 0);
    counts->top += c[2];
    counts->triangles += e.surface.items.count;
    if (top_keys != nullptr) {
      for (int n = 0; n < c[2]; ++n) top_keys->push_back(top_key(slots_->code[e.surface_own_top[n]]));
    }
    return;
  }
  // A cube on the box or in the last column or row: its codes may repeat across its surface
  // and box lists, and it is also responsible for the column beyond it.
  bool seen[cube::kNumCodes] = {};
  auto add = [&](const cube::PieceRange& pieces) {
    counts->triangles += pieces.items.count;
    for (uint8_t code : e.codes(pieces)) {
      if (seen[code]) continue;
      seen[code] = true;
      const CodeSlot& cs = slots_->code[code];
      if ((cs.dx != 0 && !last_x) || (cs.dy != 0 && !last_y)) continue;
      if (cs.plane == 2) {
        ++counts->top;
        if (top_keys != nullptr) top_keys->push_back(top_key(cs));
      } else if (cs.plane == 1 || k_ == 0) {
        ++counts->owned;
      }
    }
  };
  add(e.surface);
  while (box_faces != 0) {
    const int f = __builtin_ctz(box_faces);
    box_faces &= box_faces - 1;
    add(e.box[f]);
  }
}

void SlabExtractor::CountVolume(int64_t i, const cube::TableEntry& e, int box_faces,
                                const int32_t* reps, SlabCounts* counts,
                                std::vector<uint32_t>* top_keys) const {
  const uint32_t excluded = ExcludedClasses(e, reps);
  if (excluded == (1u << e.num_classes) - 1) return;
  const bool last_x = i == dims_[0] - 2, last_y = j_ == dims_[1] - 2;
  // Vertices: the codes some kept cell uses, in this cube's column (or beyond, at the end).
  const auto codes = e.codes(e.volume_codes);
  const auto classes = e.volume_code_classes();
  for (size_t n = 0; n < codes.size(); ++n) {
    if (!(classes[n] & ~excluded)) continue;
    const CodeSlot& cs = slots_->code[codes[n]];
    if ((cs.dx != 0 && !last_x) || (cs.dy != 0 && !last_y)) continue;
    if (cs.plane == 2) {
      ++counts->top;
      if (top_keys != nullptr) {
        top_keys->push_back(static_cast<uint32_t>(
            ((j_ + cs.dy) * dims_[0] + i + cs.dx) * kPlaneSlots + cs.plane_slot));
      }
    } else if (cs.plane == 1 || k_ == 0) {
      ++counts->owned;
    }
  }
  for (int c = 0; c < e.num_classes; ++c) {
    if (excluded >> c & 1) continue;
    if (options_.pure_tets) {
      counts->tets += e.pure_cells[c];
    } else {
      counts->tets += e.mixed_cells[c][0];
      counts->pyramids += e.mixed_cells[c][1];
      counts->prisms += e.mixed_cells[c][2];
    }
  }
  auto keep = [&](uint8_t inner, uint8_t outer) {
    return !((excluded >> inner & 1) && (outer == cube::kOutsideClass || (excluded >> outer & 1)));
  };
  auto faces = [&](const cube::PieceRange& range) {
    if (options_.pure_tets) {
      for (const cube::SurfaceTri& t : e.tris(range)) counts->face_triangles += keep(t.inner, t.outer);
    } else {
      for (const cube::CellFace& f : e.faces(range)) {
        if (keep(f.inner, f.outer)) ++(f.n == 3 ? counts->face_triangles : counts->face_quads);
      }
    }
  };
  faces(options_.pure_tets ? e.surface : e.mixed_interface);
  while (box_faces != 0) {
    const int f = __builtin_ctz(box_faces);
    box_faces &= box_faces - 1;
    faces(options_.pure_tets ? e.box[f] : e.mixed_box[f]);
  }
}

template <typename T>
void SlabExtractor::Replay(const T* lower, const T* upper, int64_t k,
                           const std::vector<CubeVisit>& visits, SurfaceTarget* target) {
  const int64_t nx = dims_[0];
  StartSlab(k);
  DirectVertices vout{&target->vertices};
  DirectTriangles tout{target};
  for (const CubeVisit& v : visits) {
    while (j_ < v.j) NextRow();
    const T* r00 = lower + v.j * nx + v.i;
    const T* r10 = upper + v.j * nx + v.i;
    const T l[8] = {r00[0], r00[1], r00[nx], r00[nx + 1], r10[0], r10[1], r10[nx], r10[nx + 1]};
    const cube::TableEntry& e = table_->entry(v.entry);
    int32_t reps[8];
    for (int c = 0; c < e.num_classes; ++c) reps[c] = l[e.first_corner[c]];
    EmitSurface(v.i, v.box_faces, e, reps, vout, tout);
  }
}

void SlabExtractor::ExtractRecorded(const uint8_t* lower, const uint8_t* upper, int64_t k,
                                    const std::vector<CubeVisit>& visits, SurfaceTarget* target) {
  switch (type_) {
    case LabelType::kUint8:
      Replay(As<uint8_t>(lower), As<uint8_t>(upper), k, visits, target);
      break;
    case LabelType::kUint16:
      Replay(As<uint16_t>(lower), As<uint16_t>(upper), k, visits, target);
      break;
    case LabelType::kInt16:
      Replay(As<int16_t>(lower), As<int16_t>(upper), k, visits, target);
      break;
    case LabelType::kInt32:
      Replay(As<int32_t>(lower), As<int32_t>(upper), k, visits, target);
      break;
  }
}

template <typename T, typename Visit>
void SlabExtractor::Sweep(const T* lower, const T* upper, int64_t k, bool uniform_cubes,
                          Visit&& visit) {
  const int64_t nx = dims_[0], ny = dims_[1], nz = dims_[2];
  StartSlab(k);
  const int z_faces = (k == 0 ? 1 << 4 : 0) | (k == nz - 2 ? 1 << 5 : 0);
  uint8_t* mixed = mixed_.data();
  // One cube: classify its labelling (restricted growth string: class of corner c among the
  // distinct labels) and hand the table entry to `visit`.
  auto cube = [&](const T* r00, const T* r01, const T* r10, const T* r11, int64_t i,
                  int box_faces) {
    const T l[8] = {r00[i], r00[i + 1], r01[i], r01[i + 1],
                    r10[i], r10[i + 1], r11[i], r11[i + 1]};
    int32_t reps[8];
    reps[0] = l[0];
    int num_classes = 1, rgs_index = 0;
    for (int c = 1; c < 8; ++c) {
      int r = 0;
      while (r < num_classes && reps[r] != static_cast<int32_t>(l[c])) ++r;
      if (r == num_classes) reps[num_classes++] = l[c];
      rgs_index += r * cube::kFactorial[c];
    }
    const int entry = cube::CubeTable::EntryIndex(static_cast<int>((i + j_ + k) & 1),
                                                  table_->partition_of_rgs_index(rgs_index));
    visit(i, box_faces, entry, table_->entry(entry), reps);
  };
  // A cube whose eight corners agree (partition 0).
  const cube::TableEntry* uniform[2] = {&table_->entry(0, 0), &table_->entry(1, 0)};
  for (int64_t j = 0; j + 1 < ny; ++j) {
    const T* r00 = lower + j * nx;
    const T* r01 = r00 + nx;
    const T* r10 = upper + j * nx;
    const T* r11 = r10 + nx;
    const int row_faces = z_faces | (j == 0 ? 1 << 2 : 0) | (j == ny - 2 ? 1 << 3 : 0);
    auto faces_of = [&](int64_t i) {
      return row_faces | (i == 0 ? 1 : 0) | (i == nx - 2 ? 2 : 0);
    };
    if (row_faces != 0) {
      for (int64_t i = 0; i + 1 < nx; ++i) cube(r00, r01, r10, r11, i, faces_of(i));
    } else {
      // Cubes 0 and nx-2 touch the x faces of the box; between them, a cube whose eight corners
      // agree holds no surface (every edge and face of it is uniform) and is visited only for
      // the volume, when its label is meshed.
      cube(r00, r01, r10, r11, 0, faces_of(0));
      const int64_t last = nx - 2;
      for (int64_t i = 1; i < last; ++i) {
        const T a = r00[i];
        mixed[i] = (a != r00[i + 1]) | (a != r01[i]) | (a != r01[i + 1]) | (a != r10[i]) |
                   (a != r10[i + 1]) | (a != r11[i]) | (a != r11[i + 1]);
      }
      int64_t i = 1;
      while (i < last) {
        if (!uniform_cubes && i + 8 <= last) {
          uint64_t word;
          std::memcpy(&word, mixed + i, 8);
          if (word == 0) {
            i += 8;
            continue;
          }
        }
        if (mixed[i]) {
          cube(r00, r01, r10, r11, i, 0);
        } else if (uniform_cubes && !options_.excluded.Contains(r00[i])) {
          const int32_t reps[8] = {static_cast<int32_t>(r00[i])};
          const int parity = static_cast<int>((i + j + k) & 1);
          visit(i, 0, cube::CubeTable::EntryIndex(parity, 0), *uniform[parity], reps);
        }
        ++i;
      }
      if (last > 0) cube(r00, r01, r10, r11, last, faces_of(last));
    }
    NextRow();
  }
}

}  // namespace mmt
