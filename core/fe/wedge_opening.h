// Wedge opening for the FE mesh: a region's wedge at a surface edge (the angle, inside the
// region, between two consecutive triangles around the edge) bounds the smallest dihedral
// angle of any tetrahedralization that keeps the surface (the region's tetrahedra at the edge
// fill exactly that angle). This measures the wedges and moves surface vertices so that none
// of a meshed region is below a bound.
#ifndef MMT_CORE_FE_WEDGE_OPENING_H_
#define MMT_CORE_FE_WEDGE_OPENING_H_

#include <cstdint>
#include <utility>
#include <vector>

#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"

namespace mmt {

// One region's sector around one edge: from triangle `from` counter-clockwise about the
// directed axis a -> b (a < b) to triangle `to`, the next triangle around the edge.
struct Wedge {
  int32_t a = 0, b = 0;
  int32_t region = 0;
  int32_t from = 0, to = 0;
  double angle_deg = 0;  // in [0, 360]
};

// Every sector of a region not in `exclude` (nor kOutsideLabel) narrower than `below_deg`
// (degrees), edges in the order of their first triangle then corner, sectors counter-clockwise
// about a -> b from the triangle of the smallest angle. An edge on a junction curve has three
// triangles or more, sorted around it; an edge of a fold (two triangles of one label pair
// folded onto each other) has one sector near 0 and one near 360. The side a triangle's normal
// points to is labels[1]'s (interface_mesh.h). Edges whose triangles' label sides disagree
// around the edge (never in a valid mesh) are skipped.
std::vector<Wedge> MeasureWedges(const InterfaceMesh& mesh, const std::vector<int32_t>& exclude,
                                 double below_deg);

struct WedgeOpeningOptions {
  // Every meshed region's wedge is raised towards this (degrees). The 128 mouse at 10 %
  // (README): 82, 44 and 43 tetrahedra below 5° with 10°, 20° and 30°.
  double min_wedge_deg = 20.0;
  // A move makes no triangle of the moved vertex with an angle below the smaller of what that
  // vertex's triangles had and the larger of this and the level's smallest angle (degrees).
  double min_triangle_angle_deg = 5.0;
  // No vertex of `reference` gets further than this from the surface (mm) and than it was,
  // and no vertex moves further than this from where it was. Negative or infinite: no bound.
  double max_distance_mm = -1.0;
  std::vector<int32_t> exclude = {0};  // regions whose wedges do not count (not meshed)
  // OpenThinGaps: a vertex nearer than this fraction of its triangles' mean edge to a
  // triangle of one of its meshed regions not on it is in a thin place of that region.
  double min_gap_fraction = 0.25;
};

struct WedgeCounts {
  int64_t moves = 0;
  int64_t below_bound_before = 0, below_bound_after = 0;  // sectors below min_wedge_deg
  double min_before_deg = 360, min_after_deg = 360;        // the smallest meshed sector
};

// Moves, in a deterministic order (sweeps over the sectors below the bound, narrowest first,
// at most 8), one vertex at a time: the apex of either triangle of a narrow sector turned about
// the edge away from the other, or an edge end moved into the sector. A move is taken when it
// raises, lexicographically, the sorted sectors (each capped at the bound) of every edge of
// the moved vertex's triangles (so the whole level's sorted sectors rise: this ends), and
//  - no triangle then meets another (the exact tolerance tests over a grid of surface_shaping)
//    and nothing enters the volume the vertex's triangles sweep (tetrahedra of its old and new
//    positions and each edge opposite it): no other vertex inside it, no triangle across its
//    inner faces (old, new, neighbour), so no region gains or loses a piece or turns over;
//  - no triangle of the vertex is degenerate, turns its normal by 90° or more, or gets a
//    smaller angle than the bound above;
//  - the vertex is not on the box (on a triangle with kOutsideLabel): box vertices stay put;
//  - the distance bounds hold (options; exact point-triangle distances).
// Connectivity never changes: every region stays closed and 2-manifold, curves whole, labels
// on their sides. `reference`: may be null (no distance bound on reference vertices).
WedgeCounts OpenWedges(InterfaceMesh* mesh, const InterfaceMesh* reference,
                       const WedgeOpeningOptions& options);

struct GapCounts {
  int64_t moves = 0;
  int64_t thin_before = 0, thin_after = 0;  // vertices in a thin place (min_gap_fraction)
};

// Thin places: a region thinner than its triangles (a vertex v of its surface nearer than
// min_gap_fraction of v's triangles' mean edge to a triangle of the region not on v, whatever
// side) makes a tetrahedron across it join its two sides, a sliver no tetrahedralization
// keeping the surface avoids. Sweeps (at most 4) over the vertices in order move each such
// vertex away from its thinnest region, along the mean normal of its triangles of that region
// pointing out of it, by the missing gap, half or a quarter of it, when that widens its
// smallest gap, does not make the sorted sectors of its edges (capped at min_wedge_deg)
// lexicographically smaller (the smallest may rise while another falls) and passes
// every check of OpenWedges (intersections, swept volume, triangle shapes, box vertices, the
// distance bounds). Connectivity never changes. Deterministic, single-threaded.
GapCounts OpenThinGaps(InterfaceMesh* mesh, const InterfaceMesh* reference,
                       const WedgeOpeningOptions& options);

// OpenWedges, then OpenThinGaps, with one bound: no vertex ends further than max_distance_mm
// from where it was before both.
std::pair<WedgeCounts, GapCounts> OpenWedgesAndThinGaps(InterfaceMesh* mesh,
                                                        const InterfaceMesh* reference,
                                                        const WedgeOpeningOptions& options);

}  // namespace mmt

#endif  // MMT_CORE_FE_WEDGE_OPENING_H_
