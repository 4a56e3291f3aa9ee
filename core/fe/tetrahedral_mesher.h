// Finite-element volume meshes: the constrained Delaunay tetrahedralization (TetGen 1.5) of a
// closed, seamless interface mesh, the surface kept exactly as it is.
#ifndef MMT_CORE_FE_TETRAHEDRAL_MESHER_H_
#define MMT_CORE_FE_TETRAHEDRAL_MESHER_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt {

struct FeMeshOptions {
  std::vector<int32_t> exclude = {0};  // labels left out (holes), as in MeshOptions::exclude
  // Largest interior edge wanted, mm (a volume bound of the regular tetrahedron of this edge on
  // every tetrahedron); 0: no bound (the mesh grades up from the surface's triangle sizes).
  double max_edge_mm = 0.0;
  // Largest radius-edge ratio of interior tetrahedra (TetGen -q); must exceed 1.0.
  double radius_edge_ratio = 1.5;
  // Smallest dihedral angle TetGen's refinement aims at (degrees; TetGen -q's second bound).
  double min_dihedral_deg = 10.0;
  int threads = 1;  // regions are tetrahedralized in parallel; the mesh does not depend on it
};

// Tetrahedralizes every region of `surface` not in options.exclude, each from its own closed
// surface, with no point added on any surface triangle (so the regions conform exactly along
// their interfaces). The result, in this library's conventions (see VolumeMesh):
//  - vertices: the surface's vertices that bound a meshed region, in the surface's order, then
//    each region's interior points, regions in increasing label order; `grid` is left empty
//    (interior points have no lattice position);
//  - tets positively oriented, tet_regions their labels, in increasing label order;
//  - face_triangles/face_triangle_labels: the surface's triangles with at least one meshed side,
//    in the surface's order, orientation and labels.
// Every region's volume is the volume its surface encloses. A region TetGen cannot mesh (its
// surface intersects itself, is open, TetGen aborts on it, ...) gives InvalidArgument naming
// the region, as do two regions whose meshes overlap (their surfaces cross). TetGen runs in a
// forked child process per region and try (see the .cc): nothing of TetGen's reaches stdout
// or stderr, and neither its exceptions nor its aborts reach the caller.
absl::StatusOr<VolumeMesh> TetrahedralizeInterfaceMesh(const InterfaceMesh& surface,
                                                       const FeMeshOptions& options);

}  // namespace mmt

#endif  // MMT_CORE_FE_TETRAHEDRAL_MESHER_H_
