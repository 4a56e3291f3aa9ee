// Surface shaping for the FE mesh: edge flips between two nearly coplanar triangles of one
// label pair inside a patch, so that the constrained tetrahedralization of the surface needs no
// flat tetrahedron (a cap over two nearly coplanar surface triangles, or a tetrahedron on a
// needle) there. Applied to a surface level itself: the FE mesh's boundary and interface faces
// are the shaped level's triangles.
#ifndef MMT_CORE_FE_SURFACE_SHAPING_H_
#define MMT_CORE_FE_SURFACE_SHAPING_H_

#include <cstdint>

#include "core/interface_mesh.h"

namespace mmt {

struct SurfaceShapingOptions {
  // The planes of the two triangles of a flipped edge, before and after, agree within this
  // (degrees: the angle between any two of the four normals). Nearly coplanar: the 128 mouse's
  // FE figures at 5°, 10° and 20° in the README.
  double max_normal_angle_deg = 10.0;
  // No vertex of `reference` (the extracted surface a level was simplified from) gets further
  // than this from the surface (mm) and than it was: one within it stays so (of those within
  // twice this; the simplifier leaves none further). Negative or infinite: no bound.
  double max_distance_mm = -1.0;
  // Threads evaluating candidate flips; the flips made do not depend on it.
  int threads = 1;
};

struct ShapingCounts {
  int64_t flips = 0;
  int64_t refused_intersection = 0, refused_distance = 0;
};

// Flips, in a deterministic order (edges queued in triangle order, then as flips change them),
// every edge shared by exactly two triangles with the same label pair (no junction-curve edge)
// whose flip raises the smaller of the two triangles' smallest angles, when the planes agree
// (options), the new edge is not an edge already, and no triangle then meets another (exact
// tolerance tests over a grid, as the simplifier's) nor lies inside the tetrahedron of the four
// corners. Vertices never move: box vertices stay on their planes, curves stay whole, every
// region stays closed and 2-manifold, and labels stay on their sides. A region's volume changes
// by the flat tetrahedra flipped over. `reference`: may be null (no distance bound).
ShapingCounts ShapeSurfaceForFe(InterfaceMesh* mesh, const InterfaceMesh* reference,
                                const SurfaceShapingOptions& options);

}  // namespace mmt

#endif  // MMT_CORE_FE_SURFACE_SHAPING_H_
