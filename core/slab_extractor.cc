#include "core/slab_extractor.h"

#include <algorithm>
#include <cstring>
#include <utility>

#include "core/cube_decomposition.h"
#include "core/cube_table.h"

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

}  // namespace

SlabExtractor::SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type, bool flip)
    : dims_(dims), type_(type), flip_(flip), table_(&cube::CubeTable::Get()), slots_(&Slots()) {
  const size_t n = static_cast<size_t>(dims[0]) * slots_->num_slots;
  for (auto& r : row_slots_) r.assign(n, 0);
  mixed_.assign(static_cast<size_t>(dims[0]) + 8, 0);
}

size_t SlabExtractor::plane_keys() const {
  return static_cast<size_t>(dims_[0] * dims_[1] * kPlaneSlots);
}

template <typename Visit>
void SlabExtractor::Dispatch(const uint8_t* lower, const uint8_t* upper, int64_t k, Visit&& visit) {
  switch (type_) {
    case LabelType::kUint8:
      Sweep(As<uint8_t>(lower), As<uint8_t>(upper), k, visit);
      break;
    case LabelType::kUint16:
      Sweep(As<uint16_t>(lower), As<uint16_t>(upper), k, visit);
      break;
    case LabelType::kInt16:
      Sweep(As<int16_t>(lower), As<int16_t>(upper), k, visit);
      break;
    case LabelType::kInt32:
      Sweep(As<int32_t>(lower), As<int32_t>(upper), k, visit);
      break;
  }
}

namespace {

// Output policy of the streaming sweep: everything into the chunk, tagged references.
struct ChunkOut {
  SurfaceChunk* chunk;
  int32_t Owned(const GridPoint& g) {
    chunk->owned.push_back(g);
    return static_cast<int32_t>((chunk->owned.size() - 1) << 2) | SurfaceChunk::kOwned;
  }
  int32_t Top(uint32_t key, const GridPoint& g) {
    chunk->top.push_back({key, g});
    return static_cast<int32_t>((chunk->top.size() - 1) << 2) | SurfaceChunk::kTop;
  }
  int32_t Bottom(uint32_t key) {
    chunk->bottom_keys.push_back(key);
    return static_cast<int32_t>((chunk->bottom_keys.size() - 1) << 2) | SurfaceChunk::kBottom;
  }
  void Add(const Triangle& t, const LabelPair& l) {
    chunk->triangles.push_back(t);
    chunk->labels.push_back(l);
  }
};

// Output policy of the in-memory driver: see SlabTarget.
struct DirectOut {
  SlabTarget* t;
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
  void Add(const Triangle& tri, const LabelPair& l) {
    t->triangles[t->triangle_count] = tri;
    t->labels[t->triangle_count++] = l;
  }
};

}  // namespace

void SlabExtractor::StartSlab(int64_t k) {
  k_ = k;
  j_ = 0;
  row_generation_ = {next_generation_, next_generation_ + 1};
  next_generation_ += 2;
}

void SlabExtractor::NextRow() {
  // Row j of grid columns is finished: its buffer becomes row j+2's, with a new generation.
  std::swap(row_slots_[0], row_slots_[1]);
  row_generation_ = {row_generation_[1], next_generation_++};
  ++j_;
}

template <typename Out>
void SlabExtractor::EmitCube(int64_t i, int box_faces, const cube::TableEntry& e,
                             const int32_t* reps, Out& out) {
  if (e.surface.items.count > 0) Emit(i, e, e.surface, reps, out);
  while (box_faces != 0) {
    const int f = __builtin_ctz(box_faces);
    box_faces &= box_faces - 1;
    Emit(i, e, e.box[f], reps, out);
  }
}

void SlabExtractor::ExtractSurface(const uint8_t* lower, const uint8_t* upper, int64_t k,
                                   SurfaceChunk* out) {
  out->Clear();
  out->slab = k;
  ChunkOut chunk_out{out};
  Dispatch(lower, upper, k,
           [&](int64_t i, int box_faces, int, const cube::TableEntry& e, const int32_t* reps) {
             EmitCube(i, box_faces, e, reps, chunk_out);
           });
}

SlabCounts SlabExtractor::CountSurface(const uint8_t* lower, const uint8_t* upper, int64_t k,
                                       std::vector<CubeVisit>* visits,
                                       std::vector<uint32_t>* top_keys) {
  SlabCounts counts;
  Dispatch(lower, upper, k,
           [&](int64_t i, int box_faces, int entry, const cube::TableEntry& e, const int32_t*) {
             Count(i, e, box_faces, &counts, top_keys);
             if (visits != nullptr) {
               visits->push_back({static_cast<int32_t>(i), static_cast<int32_t>(j_),
                                  static_cast<uint16_t>(entry), static_cast<uint8_t>(box_faces)});
             }
           });
  return counts;
}

template <typename T>
void SlabExtractor::Replay(const T* lower, const T* upper, int64_t k,
                           const std::vector<CubeVisit>& visits, SlabTarget* target) {
  const int64_t nx = dims_[0];
  StartSlab(k);
  DirectOut out{target};
  for (const CubeVisit& v : visits) {
    while (j_ < v.j) NextRow();
    const T* r00 = lower + v.j * nx + v.i;
    const T* r10 = upper + v.j * nx + v.i;
    const T l[8] = {r00[0], r00[1], r00[nx], r00[nx + 1], r10[0], r10[1], r10[nx], r10[nx + 1]};
    const cube::TableEntry& e = table_->entry(v.entry);
    int32_t reps[8];
    for (int c = 0; c < e.num_classes; ++c) reps[c] = l[e.first_corner[c]];
    EmitCube(v.i, v.box_faces, e, reps, out);
  }
}

void SlabExtractor::ExtractRecorded(const uint8_t* lower, const uint8_t* upper, int64_t k,
                                    const std::vector<CubeVisit>& visits, SlabTarget* target) {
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

void SlabExtractor::Count(int64_t i, const cube::TableEntry& e, int box_faces,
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

template <typename Out>
void SlabExtractor::Emit(int64_t i, const cube::TableEntry& e, const cube::PieceRange& pieces,
                         const int32_t* reps, Out& out) {
  const CodeSlot* slots = slots_->code.data();
  const int64_t num_slots = slots_->num_slots;
  uint64_t* const rows[2] = {row_slots_[0].data() + i * num_slots, row_slots_[1].data() + i * num_slots};
  const uint64_t generation[2] = {row_generation_[0], row_generation_[1]};
  for (uint8_t code : e.codes(pieces)) {
    const CodeSlot& cs = slots[code];
    uint64_t* entry = nullptr;
    if (cs.slot >= 0) {
      entry = rows[cs.dy] + cs.dx * num_slots + cs.slot;
      if ((*entry >> 32) == generation[cs.dy]) {
        code_refs_[code] = static_cast<int32_t>(static_cast<uint32_t>(*entry));
        continue;
      }
    }
    const GridPoint g = {static_cast<int32_t>(12 * i + cs.offset.x),
                         static_cast<int32_t>(12 * j_ + cs.offset.y),
                         static_cast<int32_t>(12 * k_ + cs.offset.z)};
    int32_t ref;
    if (cs.plane == 1 || (cs.plane == 0 && k_ == 0)) {
      ref = out.Owned(g);
    } else {
      const uint32_t key = static_cast<uint32_t>(
          ((j_ + cs.dy) * dims_[0] + i + cs.dx) * kPlaneSlots + cs.plane_slot);
      ref = cs.plane == 2 ? out.Top(key, g) : out.Bottom(key);
    }
    code_refs_[code] = ref;
    if (entry != nullptr) *entry = (generation[cs.dy] << 32) | static_cast<uint32_t>(ref);
  }
  for (const cube::SurfaceTri& t : e.tris(pieces)) {
    int32_t a = code_refs_[t.v[0]], b = code_refs_[t.v[1]], c = code_refs_[t.v[2]];
    int32_t la = reps[t.inner];
    int32_t lb = t.outer == cube::kOutsideClass ? kOutsideLabel : reps[t.outer];
    bool reverse = flip_;
    if (lb != kOutsideLabel && la > lb) {
      std::swap(la, lb);
      reverse = !reverse;
    }
    if (reverse) std::swap(b, c);
    out.Add({a, b, c}, {la, lb});
  }
}

template <typename T, typename Visit>
void SlabExtractor::Sweep(const T* lower, const T* upper, int64_t k, Visit&& visit) {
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
      // Cubes 0 and nx-2 touch the x faces of the box; the ones between are skipped when all
      // eight corners agree (they hold no vertex: every edge and face of theirs is uniform).
      cube(r00, r01, r10, r11, 0, faces_of(0));
      const int64_t last = nx - 2;
      for (int64_t i = 1; i < last; ++i) {
        const T a = r00[i];
        mixed[i] = (a != r00[i + 1]) | (a != r01[i]) | (a != r01[i + 1]) | (a != r10[i]) |
                   (a != r10[i + 1]) | (a != r11[i]) | (a != r11[i + 1]);
      }
      int64_t i = 1;
      while (i < last) {
        if (i + 8 <= last) {
          uint64_t word;
          std::memcpy(&word, mixed + i, 8);
          if (word == 0) {
            i += 8;
            continue;
          }
        }
        if (mixed[i]) cube(r00, r01, r10, r11, i, 0);
        ++i;
      }
      if (last > 0) cube(r00, r01, r10, r11, last, faces_of(last));
    }
    NextRow();
  }
}

}  // namespace mmt
