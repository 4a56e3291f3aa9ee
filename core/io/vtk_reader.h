// Reads back the VTK unstructured grids mmt writes (see vtk_writer.h): XML .vtu with appended
// raw binary data, UInt64 headers, little-endian, and legacy binary .vtk. Other encodings are
// refused with a message.
#ifndef MMT_CORE_IO_VTK_READER_H_
#define MMT_CORE_IO_VTK_READER_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt {

struct VtuCellArray {
  std::string name;
  int components = 1;
  std::vector<int32_t> values;  // components per cell
};

struct VtuGrid {
  std::vector<Vec3> points;
  std::vector<int32_t> connectivity;
  std::vector<int32_t> offsets;  // end offset of each cell
  std::vector<uint8_t> types;
  std::vector<VtuCellArray> cell_data;
};

// Checks the sizes: offsets increasing within connectivity, every index a point, one type and
// one tuple per cell.
absl::StatusOr<VtuGrid> ReadVtu(const std::string& path);

// The legacy binary .vtk unstructured grids mmt writes (big-endian, double points, int32 cells,
// int field arrays), into the same structure.
absl::StatusOr<VtuGrid> ReadLegacyVtk(const std::string& path);

// A mesh file mmt wrote (.vtu, or .vtk legacy), by its content: triangles with cell array "labels"
// (2 components) are an interface mesh; tetrahedra, pyramids and wedges with "region" a volume mesh
// (wedges turned back to this library's prism convention; faces left empty).
struct MeshFile {
  std::optional<InterfaceMesh> surface;
  std::optional<VolumeMesh> volume;
};
absl::StatusOr<MeshFile> ReadMeshFile(const std::string& path);

}  // namespace mmt

#endif  // MMT_CORE_IO_VTK_READER_H_
