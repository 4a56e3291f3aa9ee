// The sweep's inner loop: the interface pieces of one cube layer (two adjacent slices).
#ifndef MMT_CORE_SLAB_EXTRACTOR_H_
#define MMT_CORE_SLAB_EXTRACTOR_H_

#include <array>
#include <cstdint>
#include <vector>

#include "core/interface_mesh.h"
#include "core/label_volume.h"

namespace mmt {

// Interface pieces of cube layer k, numbered locally: vertex ids index `vertices` in order of
// creation; each vertex appears once per slab.
struct SlabSurface {
  int64_t k = 0;
  std::vector<GridPoint> vertices;
  std::vector<Triangle> triangles;  // slab-local vertex ids
  std::vector<LabelPair> labels;    // per triangle, canonical order (see LabelPair)

  void Clear() {
    vertices.clear();
    triangles.clear();
    labels.clear();
  }
};

// Per-thread scratch for extracting slabs of one volume. Not thread-safe; cheap to reuse.
class SlabExtractor {
 public:
  SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type);

  // Extracts the interfaces inside cube layer k and the box faces it touches. `lower` and
  // `upper` hold slices k and k+1 (dims[0] * dims[1] labels of the extractor's type, x fastest).
  void ExtractSurface(const uint8_t* lower, const uint8_t* upper, int64_t k, SlabSurface* out);

 private:
  template <typename T>
  void Run(const T* lower, const T* upper, int64_t k, SlabSurface* out);
  template <typename T>
  void Cube(const T* r00, const T* r01, const T* r10, const T* r11, int64_t i, int64_t j,
            int64_t k, int box_faces, SlabSurface* out);

  int32_t Resolve(int code, int64_t i, int64_t j, int64_t k, SlabSurface* out);
  void ResetRow(int row);

  std::array<int64_t, 3> dims_;
  LabelType type_;
  // Vertex ids of the shared positions of two rows of grid columns (row j and j+1 of the cube
  // row being swept): [(i * slots) + slot], -1 when not yet created in this slab.
  std::array<std::vector<int32_t>, 2> row_ids_;
  std::array<std::vector<uint32_t>, 2> touched_;
  std::vector<uint8_t> mixed_;
  std::array<int32_t, 101> code_ids_{};
};

}  // namespace mmt

#endif  // MMT_CORE_SLAB_EXTRACTOR_H_
