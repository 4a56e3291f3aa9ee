// Interface meshes and region surfaces to files.
#ifndef MMT_CORE_IO_SURFACE_WRITERS_H_
#define MMT_CORE_IO_SURFACE_WRITERS_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/interface_mesh.h"

namespace mmt {

enum class SurfaceFormat { kVtu, kVtk, kPly, kMsh };
// By extension: .vtu, .vtk, .ply, .msh.
absl::StatusOr<SurfaceFormat> SurfaceFormatOfPath(const std::string& path);

// The whole interface mesh, each triangle with its label pair:
//   .vtu  VTK_TRIANGLE cells, cell array "labels" (Int32, 2 components)
//   .vtk  legacy binary, the same cells, field array "labels"
//   .ply  binary little-endian, face properties label0 and label1
//   .msh  Gmsh 4.1, one surface entity and physical surface per label pair, named "A_B"
//         (B = "outside" on the box); `binary` selects Gmsh's binary encoding
absl::Status WriteInterfaceMesh(const std::string& path, const InterfaceMesh& mesh,
                                bool binary = false);

enum class RegionFormat { kStl, kObj, kPly, kOff };
absl::StatusOr<RegionFormat> ParseRegionFormat(std::string_view name);
std::string_view RegionFormatExtension(RegionFormat format);  // "stl", ...

// One closed surface, outward normals. STL is binary (float32), PLY binary (float64).
absl::Status WriteRegionSurface(const std::string& path, const RegionSurface& surface,
                                RegionFormat format);

// Every region's closed surface as DIR/region_<label>.<ext>; creates DIR. Returns the paths.
absl::StatusOr<std::vector<std::string>> WriteRegionSurfaces(const std::string& dir,
                                                             const InterfaceMesh& mesh,
                                                             RegionFormat format);

// Name of a label pair's Gmsh physical group: "3_5", or "3_outside".
std::string LabelPairName(const LabelPair& pair);

}  // namespace mmt

#endif  // MMT_CORE_IO_SURFACE_WRITERS_H_
