// Checks of volume meshes: orientation, conformity, and agreement with the interface mesh.
#ifndef MMT_TESTS_VOLUME_SUPPORT_H_
#define MMT_TESTS_VOLUME_SUPPORT_H_

#include <string>

#include "core/grid/label_set.h"
#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt::testing {

// 6 x signed volume of a tetrahedron.
double Tet6(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// Every cell positively oriented (each in tetrahedra); every face of a cell shared by exactly
// two cells with opposite orientations, or on the box, or between a cell and an excluded
// region (then listed in the mesh's faces); quads matched by quads. Empty string when all hold.
std::string CheckConformity(const VolumeMesh& mesh, const VolumeGeometry& geometry,
                            const LabelSet& excluded);

// The volume mesh's listed faces are exactly the interface mesh's triangles (quads covered by
// exactly two of them) minus those between two excluded regions; and each region's cell volume
// equals the volume its surface encloses, to `tolerance` relative.
std::string CheckAgreesWithSurface(const VolumeMesh& mesh, const InterfaceMesh& surface,
                                   const LabelSet& excluded, double tolerance);

// Total cell volume.
double CellVolume(const VolumeMesh& mesh);

}  // namespace mmt::testing

#endif  // MMT_TESTS_VOLUME_SUPPORT_H_
