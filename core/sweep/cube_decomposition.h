// Multiregional marching tetrahedra, one cube at a time (Cong et al. 2005, sections 2 and 4),
// with the face-intrinsic rule that keeps neighbouring tetrahedra conforming.
//
// A cube is the 8 grid nodes (base + {0,1}^3); corner c = x + 2y + 4z. It splits into 5
// tetrahedra: the central one joins the corners whose global index sum i+j+k is even, so every
// face diagonal joins two even nodes and neighbouring cubes agree on their shared faces.
//
// Per tetrahedron, by its corner labels:
//   1 label       the whole tetrahedron, no surface.
//   2 labels 1+3  (case I) triangle on the three edge midpoints; corner tet + prism.
//   2 labels 2+2  (case II) planar quad on four midpoints; two prisms.
//   3 or 4 labels every face is split by itself alone (below); the pieces are cones from the
//                 tetrahedron's centroid over the face pieces; the surface is the cones over
//                 the segments that separate face pieces of different labels.
// Face split (depends on the face's three labels only, so both tetrahedra sharing a face agree):
//   1 label   the whole triangle;
//   2 labels  the segment between the two midpoints on the edges of the singleton cuts off
//             a triangle (singleton) and a quad (the pair);
//   3 labels  the face centroid and the three midpoints cut three kites, one per corner.
// Quads are split, where a split is needed, by the diagonal from their vertex that is smallest
// in the global vertex order (Dompierre et al. 1999): (z, y, x) of the vertex position,
// lexicographic. Kites are split along their corner-centroid diagonal.
//
// Vertices are named by cube-local codes; each code is a position on the grid in twelfths of a
// voxel, so a vertex's identity is intrinsic to the grid (node, edge, face, tetrahedron).
#ifndef MMT_CORE_SWEEP_CUBE_DECOMPOSITION_H_
#define MMT_CORE_SWEEP_CUBE_DECOMPOSITION_H_

#include <array>
#include <cstdint>
#include <vector>

namespace mmt::cube {

// Codes: [0,8) corner nodes, [8,36) edge midpoints (by corner pair), [36,92) triangle centroids
// (by corner triple), 92 the centroid of the central tetrahedron (the cube centre), [93,101) the
// centroid of the corner tetrahedron at corner c (93 + c). No code depends on the parity.
inline constexpr int kNumCodes = 101;
// Class of the space outside the volume's box.
inline constexpr uint8_t kOutsideClass = 255;

int EdgeCode(int a, int b);
int FaceCode(int a, int b, int c);
// Centroid code of a tetrahedron given by its 4 corners (one of the cube's 5).
int TetCentroidCode(const std::array<uint8_t, 4>& corners);

// Position of a code relative to the cube's base node, in twelfths of a voxel: [0, 12]^3.
struct Offset12 {
  int32_t x, y, z;
};
Offset12 CodeOffset(int code);
// True when the code's position lies strictly inside the cube (no other cube uses it).
bool CodeIsInterior(int code);
// The global vertex order restricted to one cube: (z, y, x) lexicographic on positions.
bool CodeLess(int a, int b);

// The 5 tetrahedra (corner ids) of a cube whose base node has index-sum parity `parity`.
// Index 0 is the central tetrahedron.
std::array<std::array<uint8_t, 4>, 5> CubeTets(int parity);

enum class CellType : uint8_t { kTet = 4, kPyramid = 5, kPrism = 6 };

// An interface triangle. Its normal (counter-clockwise order) points from class `inner` into
// class `outer`; `outer` is kOutsideClass for faces on the box.
struct SurfaceTri {
  std::array<uint8_t, 3> v;
  uint8_t inner;
  uint8_t outer;
};

// A volume element, positively oriented in this library's convention:
//   kTet      (v0..v3) with det(v1-v0, v2-v0, v3-v0) > 0;
//   kPyramid  base quad (v0..v3) cyclic, apex v4; det(v1-v0, v2-v0, v4-v0) > 0;
//   kPrism    triangles (v0,v1,v2) and (v3,v4,v5), edges vi-v(i+3); det(v1-v0, v2-v0, v3-v0) > 0.
struct VolumeCell {
  CellType type;
  uint8_t cls;
  std::array<uint8_t, 6> v;
};

// A face of the mixed volume mesh between two classes or on the box: a triangle (n = 3) or a
// planar quad (n = 4, cyclic), normal from `inner` into `outer` (kOutsideClass on the box).
struct CellFace {
  uint8_t n;
  std::array<uint8_t, 4> v;
  uint8_t inner;
  uint8_t outer;
};

struct CubePieces {
  std::vector<SurfaceTri> surface;               // interfaces between classes inside the cube
  std::array<std::vector<SurfaceTri>, 6> box;    // pieces of cube face f = 2*axis + side
  std::vector<VolumeCell> mixed;                 // tetrahedra, prisms and pyramids
  std::vector<VolumeCell> pure;                  // the same space in tetrahedra only
  // The faces of the mixed cells between classes, and on cube face f. They cover the same
  // ground as `surface` and `box`, with each quad kept whole where it is a face of a prism or
  // pyramid (the pure cells' faces are exactly `surface` and `box`).
  std::vector<CellFace> mixed_interface;
  std::array<std::vector<CellFace>, 6> mixed_box;
};

// A tetrahedron's face pieces, triangulated, each with its class; orientation unspecified.
struct ClassTri {
  std::array<uint8_t, 3> v;
  uint8_t cls;
};
std::vector<ClassTri> TriangulateFace(int a, int b, int c, const std::array<uint8_t, 8>& classes);

// Appends the pieces of tetrahedron `tet` (corners) to `out`; `classes` gives each corner's class.
void SplitTet(const std::array<uint8_t, 4>& corners, const std::array<uint8_t, 8>& classes,
              CubePieces* out);

// The pieces of a whole cube.
CubePieces SplitCube(int parity, const std::array<uint8_t, 8>& classes);

// Signed volume times 6 of four code positions, in twelfths of a voxel cubed.
int64_t Orient(int a, int b, int c, int d);

}  // namespace mmt::cube

#endif  // MMT_CORE_SWEEP_CUBE_DECOMPOSITION_H_
