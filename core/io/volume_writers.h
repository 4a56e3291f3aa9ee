// Volume meshes to files.
#ifndef MMT_CORE_IO_VOLUME_WRITERS_H_
#define MMT_CORE_IO_VOLUME_WRITERS_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/volume_mesh.h"

namespace mmt {

enum class VolumeFormat { kVtu, kMsh, kMedit, kTetGen, kMmc };

// By the path: .vtu, .msh, .mesh, .node / .ele (TetGen), or "mmc:PREFIX".
absl::StatusOr<VolumeFormat> VolumeFormatOfPath(const std::string& path);
// Whether the format holds tetrahedra only (then the mesh must be made with pure_tets).
bool FormatNeedsTetrahedra(VolumeFormat format);
// The files a volume path names: one, or three for TetGen (.node, .ele, .face), or two for MMC
// (node_PREFIX.dat, elem_PREFIX.dat).
std::vector<std::string> VolumeFilesOfPath(const std::string& path);

// Writes the cells with their region labels, and (msh, mesh, TetGen) the faces between regions
// and on the meshed part's boundary with their label pairs:
//   .vtu      VTK_TETRA, VTK_PYRAMID, VTK_WEDGE cells, cell array "region" (Int32)
//   .msh      Gmsh 4.1 (binary when `binary`): a volume entity and physical volume per label
//             (tag = label for labels >= 1; labels <= 0 get tags above the largest label;
//             named "region_<label>"), a surface entity and physical surface per label pair
//             (named "A_B" or "A_outside")
//   .mesh     Medit: cells referenced by label, faces by label-pair index (listed in comments)
//   .node/.ele/.face  TetGen, 1-based, region attribute = label, face marker = label-pair index
//   mmc:P     MMC's node_P.dat and elem_P.dat (label as the 5th column after the index)
// Every cell is positively oriented in the format's convention: det(v1-v0, v2-v0, v3-v0) > 0
// for tetrahedra; Gmsh prisms and pyramids as this library's; VTK wedges mirrored.
// Files appear complete or not at all.
absl::Status WriteVolumeMesh(const std::string& path, const VolumeMesh& mesh, bool binary = false);

}  // namespace mmt

#endif  // MMT_CORE_IO_VOLUME_WRITERS_H_
