#include "core/slab_extractor.h"

#include <algorithm>
#include <cstring>
#include <utility>

#include "core/cube_decomposition.h"
#include "core/cube_table.h"

namespace mmt {
namespace {

// Where a cube-local code's vertex is remembered between cubes of one slab: the grid column
// (i + dx, j + dy) holds `slot`, one per distinct position on the column's shared surfaces
// (its bottom and top plane, its x = i and y = j walls). Interior codes have slot -1.
struct CodeSlot {
  int8_t dx = 0, dy = 0;
  int16_t slot = -1;
  cube::Offset12 offset{0, 0, 0};
};

struct SlotTable {
  std::array<CodeSlot, cube::kNumCodes> code;
  int num_slots = 0;

  SlotTable() {
    std::vector<std::array<int, 3>> positions;
    for (int c = 0; c < cube::kNumCodes; ++c) {
      CodeSlot& cs = code[c];
      cs.offset = cube::CodeOffset(c);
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
    }
    num_slots = static_cast<int>(positions.size());
  }
};

const SlotTable& Slots() {
  static const SlotTable* const table = new SlotTable();
  return *table;
}

template <typename T>
const T* As(const uint8_t* p) {
  return reinterpret_cast<const T*>(p);
}

}  // namespace

SlabExtractor::SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type)
    : dims_(dims), type_(type) {
  const size_t n = static_cast<size_t>(dims[0]) * Slots().num_slots;
  for (auto& r : row_ids_) r.assign(n, -1);
  mixed_.assign(static_cast<size_t>(dims[0]) + 8, 0);
  (void)cube::CubeTable::Get();
}

void SlabExtractor::ExtractSurface(const uint8_t* lower, const uint8_t* upper, int64_t k,
                                   SlabSurface* out) {
  out->Clear();
  out->k = k;
  switch (type_) {
    case LabelType::kUint8:
      Run(As<uint8_t>(lower), As<uint8_t>(upper), k, out);
      break;
    case LabelType::kUint16:
      Run(As<uint16_t>(lower), As<uint16_t>(upper), k, out);
      break;
    case LabelType::kInt16:
      Run(As<int16_t>(lower), As<int16_t>(upper), k, out);
      break;
    case LabelType::kInt32:
      Run(As<int32_t>(lower), As<int32_t>(upper), k, out);
      break;
  }
}

void SlabExtractor::ResetRow(int row) {
  int32_t* ids = row_ids_[row].data();
  for (uint32_t idx : touched_[row]) ids[idx] = -1;
  touched_[row].clear();
}

int32_t SlabExtractor::Resolve(int code, int64_t i, int64_t j, int64_t k, SlabSurface* out) {
  const CodeSlot& cs = Slots().code[code];
  auto create = [&] {
    out->vertices.push_back({static_cast<int32_t>(12 * i + cs.offset.x),
                             static_cast<int32_t>(12 * j + cs.offset.y),
                             static_cast<int32_t>(12 * k + cs.offset.z)});
    return static_cast<int32_t>(out->vertices.size() - 1);
  };
  if (cs.slot < 0) return create();
  const uint32_t idx = static_cast<uint32_t>((i + cs.dx) * Slots().num_slots + cs.slot);
  int32_t& id = row_ids_[cs.dy][idx];
  if (id < 0) {
    id = create();
    touched_[cs.dy].push_back(idx);
  }
  return id;
}

template <typename T>
void SlabExtractor::Cube(const T* r00, const T* r01, const T* r10, const T* r11, int64_t i,
                         int64_t j, int64_t k, int box_faces, SlabSurface* out) {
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
  const cube::CubeTable& table = cube::CubeTable::Get();
  const cube::TableEntry& e =
      table.entry(static_cast<int>((i + j + k) & 1), table.partition_of_rgs_index(rgs_index));

  auto emit = [&](const cube::PieceRange& pieces) {
    for (uint8_t code : table.codes(pieces.codes)) code_ids_[code] = Resolve(code, i, j, k, out);
    for (const cube::SurfaceTri& t : table.tris(pieces.items)) {
      int32_t a = code_ids_[t.v[0]], b = code_ids_[t.v[1]], c = code_ids_[t.v[2]];
      int32_t la = reps[t.inner];
      int32_t lb = t.outer == cube::kOutsideClass ? kOutsideLabel : reps[t.outer];
      if (lb != kOutsideLabel && la > lb) {
        std::swap(la, lb);
        std::swap(b, c);
      }
      out->triangles.push_back({a, b, c});
      out->labels.push_back({la, lb});
    }
  };
  if (e.surface.items.count > 0) emit(e.surface);
  while (box_faces != 0) {
    const int f = __builtin_ctz(box_faces);
    box_faces &= box_faces - 1;
    emit(e.box[f]);
  }
}

template <typename T>
void SlabExtractor::Run(const T* lower, const T* upper, int64_t k, SlabSurface* out) {
  const int64_t nx = dims_[0], ny = dims_[1], nz = dims_[2];
  const int z_faces = (k == 0 ? 1 << 4 : 0) | (k == nz - 2 ? 1 << 5 : 0);
  uint8_t* mixed = mixed_.data();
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
      for (int64_t i = 0; i + 1 < nx; ++i) Cube(r00, r01, r10, r11, i, j, k, faces_of(i), out);
    } else {
      // Cubes 0 and nx-2 touch the x faces of the box; the ones between are skipped when all
      // eight corners agree.
      Cube(r00, r01, r10, r11, 0, j, k, faces_of(0), out);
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
        if (mixed[i]) Cube(r00, r01, r10, r11, i, j, k, 0, out);
        ++i;
      }
      if (last > 0) Cube(r00, r01, r10, r11, last, j, k, faces_of(last), out);
    }
    // Row j of grid columns is finished; row j+1 becomes the lower row of the next cube row.
    ResetRow(0);
    std::swap(row_ids_[0], row_ids_[1]);
    std::swap(touched_[0], touched_[1]);
  }
  ResetRow(0);
  ResetRow(1);
}

}  // namespace mmt
