// The sweep's inner loop: the interface pieces of one cube layer (two adjacent slices).
#ifndef MMT_CORE_SLAB_EXTRACTOR_H_
#define MMT_CORE_SLAB_EXTRACTOR_H_

#include <array>
#include <cstdint>
#include <vector>

#include "core/interface_mesh.h"
#include "core/label_volume.h"
#include "core/mesh_sink.h"

namespace mmt {

namespace cube {
class CubeTable;
class TableEntry;
struct PieceRange;
}
struct SlabCodeSlots;

// A vertex of a slab on one of its two horizontal planes: its local id and its key on the
// plane (unique per position; see PlaneKey in slab_extractor.cc).
struct PlaneVertex {
  uint32_t key;
  int32_t local;
};

// Per-thread scratch for extracting slabs of one volume. Not thread-safe; cheap to reuse.
class SlabExtractor {
 public:
  // `flip`: emit triangles clockwise in index space (for direction matrices that reverse
  // orientation, so that they are counter-clockwise in physical space).
  SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type, bool flip);

  // Fills out->grid, triangles and labels with the interfaces inside cube layer k and the box
  // faces it touches, numbered locally (each vertex once), and lists the vertices on the
  // slab's bottom (z = k) and top (z = k + 1) planes. `lower` and `upper` hold slices k and
  // k+1 (dims[0] * dims[1] labels of the extractor's type, x fastest).
  void ExtractSurface(const uint8_t* lower, const uint8_t* upper, int64_t k, SurfaceChunk* out,
                      std::vector<PlaneVertex>* bottom, std::vector<PlaneVertex>* top);

  // Number of distinct keys PlaneVertex::key can take for these dims.
  static size_t PlaneKeyCount(const std::array<int64_t, 3>& dims);

 private:
  template <typename T>
  void Run(const T* lower, const T* upper, int64_t k);
  template <typename T>
  void Cube(const T* r00, const T* r01, const T* r10, const T* r11, int64_t i, int box_faces);
  void Emit(int64_t i, const cube::TableEntry& e, const cube::PieceRange& pieces,
            const int32_t* reps);

  std::array<int64_t, 3> dims_;
  LabelType type_;
  bool flip_;
  const cube::CubeTable* table_;
  const SlabCodeSlots* slots_;
  // Vertex ids at the shared positions of two rows of grid columns (the rows j and j+1 of the
  // cube row being swept), entry (column * slots + slot). An entry is (generation << 32 | id);
  // it is valid when its generation is the row's, so rows never need clearing.
  std::array<std::vector<uint64_t>, 2> row_slots_;
  std::array<uint64_t, 2> row_generation_ = {0, 0};
  uint64_t next_generation_ = 1;
  std::vector<uint8_t> mixed_;
  std::array<int32_t, 101> code_ids_{};
  // Current slab.
  int64_t j_ = 0, k_ = 0;
  SurfaceChunk* out_ = nullptr;
  std::vector<PlaneVertex>* bottom_ = nullptr;
  std::vector<PlaneVertex>* top_ = nullptr;
};

}  // namespace mmt

#endif  // MMT_CORE_SLAB_EXTRACTOR_H_
