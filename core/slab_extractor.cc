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

size_t SlabExtractor::PlaneKeyCount(const std::array<int64_t, 3>& dims) {
  return static_cast<size_t>(dims[0] * dims[1] * kPlaneSlots);
}

SlabExtractor::SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type, bool flip)
    : dims_(dims), type_(type), flip_(flip), table_(&cube::CubeTable::Get()), slots_(&Slots()) {
  const size_t n = static_cast<size_t>(dims[0]) * slots_->num_slots;
  for (auto& r : row_slots_) r.assign(n, 0);
  mixed_.assign(static_cast<size_t>(dims[0]) + 8, 0);
}

void SlabExtractor::ExtractSurface(const uint8_t* lower, const uint8_t* upper, int64_t k,
                                   SurfaceChunk* out, std::vector<PlaneVertex>* bottom,
                                   std::vector<PlaneVertex>* top) {
  out->Clear();
  bottom->clear();
  top->clear();
  out->slab = k;
  out_ = out;
  bottom_ = bottom;
  top_ = top;
  k_ = k;
  switch (type_) {
    case LabelType::kUint8:
      Run(As<uint8_t>(lower), As<uint8_t>(upper), k);
      break;
    case LabelType::kUint16:
      Run(As<uint16_t>(lower), As<uint16_t>(upper), k);
      break;
    case LabelType::kInt16:
      Run(As<int16_t>(lower), As<int16_t>(upper), k);
      break;
    case LabelType::kInt32:
      Run(As<int32_t>(lower), As<int32_t>(upper), k);
      break;
  }
  out_ = nullptr;
}

void SlabExtractor::Emit(int64_t i, const cube::TableEntry& e, const cube::PieceRange& pieces,
                         const int32_t* reps) {
  const CodeSlot* slots = slots_->code.data();
  const int num_slots = slots_->num_slots;
  Buffer<GridPoint>& grid = out_->grid;
  for (uint8_t code : e.codes(pieces)) {
    const CodeSlot& cs = slots[code];
    uint64_t* entry = nullptr;
    if (cs.slot >= 0) {
      entry = &row_slots_[cs.dy][(i + cs.dx) * num_slots + cs.slot];
      if ((*entry >> 32) == row_generation_[cs.dy]) {
        code_ids_[code] = static_cast<int32_t>(*entry);
        continue;
      }
    }
    const int32_t id = static_cast<int32_t>(grid.size());
    grid.push_back({static_cast<int32_t>(12 * i + cs.offset.x),
                    static_cast<int32_t>(12 * j_ + cs.offset.y),
                    static_cast<int32_t>(12 * k_ + cs.offset.z)});
    code_ids_[code] = id;
    if (entry != nullptr) {
      *entry = (row_generation_[cs.dy] << 32) | static_cast<uint32_t>(id);
      if (cs.plane != 1) {
        const uint32_t key = static_cast<uint32_t>(
            ((j_ + cs.dy) * dims_[0] + i + cs.dx) * kPlaneSlots + cs.plane_slot);
        (cs.plane == 0 ? bottom_ : top_)->push_back({key, id});
      }
    }
  }
  for (const cube::SurfaceTri& t : e.tris(pieces)) {
    int32_t a = code_ids_[t.v[0]], b = code_ids_[t.v[1]], c = code_ids_[t.v[2]];
    int32_t la = reps[t.inner];
    int32_t lb = t.outer == cube::kOutsideClass ? kOutsideLabel : reps[t.outer];
    bool reverse = flip_;
    if (lb != kOutsideLabel && la > lb) {
      std::swap(la, lb);
      reverse = !reverse;
    }
    if (reverse) std::swap(b, c);
    out_->triangles.push_back({a, b, c});
    out_->labels.push_back({la, lb});
  }
}

template <typename T>
void SlabExtractor::Cube(const T* r00, const T* r01, const T* r10, const T* r11, int64_t i,
                         int box_faces) {
  const T l[8] = {r00[i], r00[i + 1], r01[i], r01[i + 1], r10[i], r10[i + 1], r11[i], r11[i + 1]};
  // Restricted growth string of the labelling: class of corner c among the distinct labels.
  int32_t reps[8];
  reps[0] = l[0];
  int num_classes = 1, rgs_index = 0;
  for (int c = 1; c < 8; ++c) {
    int r = 0;
    while (r < num_classes && reps[r] != static_cast<int32_t>(l[c])) ++r;
    if (r == num_classes) reps[num_classes++] = l[c];
    rgs_index += r * cube::kFactorial[c];
  }
  const cube::TableEntry& e = table_->entry(static_cast<int>((i + j_ + k_) & 1),
                                            table_->partition_of_rgs_index(rgs_index));
  if (e.surface.items.count > 0) Emit(i, e, e.surface, reps);
  while (box_faces != 0) {
    const int f = __builtin_ctz(box_faces);
    box_faces &= box_faces - 1;
    Emit(i, e, e.box[f], reps);
  }
}

template <typename T>
void SlabExtractor::Run(const T* lower, const T* upper, int64_t k) {
  const int64_t nx = dims_[0], ny = dims_[1], nz = dims_[2];
  const int z_faces = (k == 0 ? 1 << 4 : 0) | (k == nz - 2 ? 1 << 5 : 0);
  uint8_t* mixed = mixed_.data();
  row_generation_ = {next_generation_, next_generation_ + 1};
  next_generation_ += 2;
  for (int64_t j = 0; j + 1 < ny; ++j) {
    j_ = j;
    const T* r00 = lower + j * nx;
    const T* r01 = r00 + nx;
    const T* r10 = upper + j * nx;
    const T* r11 = r10 + nx;
    const int row_faces = z_faces | (j == 0 ? 1 << 2 : 0) | (j == ny - 2 ? 1 << 3 : 0);
    auto faces_of = [&](int64_t i) {
      return row_faces | (i == 0 ? 1 : 0) | (i == nx - 2 ? 2 : 0);
    };
    if (row_faces != 0) {
      for (int64_t i = 0; i + 1 < nx; ++i) Cube(r00, r01, r10, r11, i, faces_of(i));
    } else {
      // Cubes 0 and nx-2 touch the x faces of the box; the ones between are skipped when all
      // eight corners agree.
      Cube(r00, r01, r10, r11, 0, faces_of(0));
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
        if (mixed[i]) Cube(r00, r01, r10, r11, i, 0);
        ++i;
      }
      if (last > 0) Cube(r00, r01, r10, r11, last, faces_of(last));
    }
    // Row j of grid columns is finished: its buffer becomes row j+2's, with a new generation.
    std::swap(row_slots_[0], row_slots_[1]);
    row_generation_ = {row_generation_[1], next_generation_++};
  }
}

}  // namespace mmt
