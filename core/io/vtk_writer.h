// VTK unstructured grids: XML .vtu (appended raw binary) and legacy .vtk (binary).
#ifndef MMT_CORE_IO_VTK_WRITER_H_
#define MMT_CORE_IO_VTK_WRITER_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/interface_mesh.h"

namespace mmt {

// VTK cell type codes.
inline constexpr uint8_t kVtkTriangle = 5;
inline constexpr uint8_t kVtkTetra = 10;
inline constexpr uint8_t kVtkWedge = 13;
inline constexpr uint8_t kVtkPyramid = 14;

struct VtkCellArray {
  std::string name;
  int components = 1;
  std::span<const int32_t> values;  // components per cell
};

// An unstructured grid: cell c uses connectivity[offsets[c-1] .. offsets[c]) (offsets[-1] = 0)
// and has VTK type types[c].
struct VtkGrid {
  std::span<const Vec3> points;
  std::span<const int32_t> connectivity;
  std::span<const int32_t> offsets;  // end offset of each cell
  std::span<const uint8_t> types;
  std::vector<VtkCellArray> cell_data;
};

// Written atomically; the format by extension (.vtu or .vtk).
absl::Status WriteVtu(const std::string& path, const VtkGrid& grid);
absl::Status WriteLegacyVtk(const std::string& path, const VtkGrid& grid, const std::string& title);

}  // namespace mmt

#endif  // MMT_CORE_IO_VTK_WRITER_H_
