// The multi-region interface mesh: every interface between two regions stored once.
#ifndef MMT_CORE_INTERFACE_MESH_H_
#define MMT_CORE_INTERFACE_MESH_H_

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/buffer.h"

namespace mmt {

using Vec3 = std::array<double, 3>;

// A vertex position on the grid in twelfths of a voxel, index space: (12i, 12j, 12k) is the
// node of voxel (i, j, k). Midpoints, face and tetrahedron centroids all fall on this lattice,
// and no two mesh vertices share one, so it is the vertex's grid-intrinsic identity.
struct GridPoint {
  int32_t x, y, z;
  friend bool operator==(const GridPoint&, const GridPoint&) = default;
};

using Triangle = std::array<int32_t, 3>;
// (labels[0], labels[1]): the triangle's normal (counter-clockwise order) points from region
// labels[0] into region labels[1]. labels[1] is kOutsideLabel (-1) on the volume's box;
// otherwise labels[0] < labels[1].
using LabelPair = std::array<int32_t, 2>;

struct InterfaceMesh {
  Buffer<GridPoint> grid;        // per vertex
  Buffer<Vec3> positions;        // per vertex, mm in the image's physical space
  Buffer<Triangle> triangles;
  Buffer<LabelPair> labels;      // per triangle

  size_t num_vertices() const { return positions.size(); }
  size_t num_triangles() const { return triangles.size(); }
};

// One region's closed surface with outward normals and its own compact vertex numbering.
struct RegionSurface {
  int32_t label = 0;
  std::vector<Vec3> positions;
  std::vector<Triangle> triangles;
  std::vector<int32_t> source_vertex;  // per vertex: its index in the interface mesh
};

// The triangles around each vertex (CSR): those of vertex v are
// triangles[start[v] .. start[v + 1]), in increasing order.
struct VertexTriangles {
  std::vector<int32_t> start, triangles;
};
VertexTriangles IncidentTriangles(const InterfaceMesh& mesh);

// Labels of the regions in the mesh (every label but kOutsideLabel), sorted.
std::vector<int32_t> RegionLabels(const InterfaceMesh& mesh);

// Every region's surface, in the order of RegionLabels. A triangle appears in both regions it
// separates, flipped for labels[1].
std::vector<RegionSurface> ExtractRegionSurfaces(const InterfaceMesh& mesh);

}  // namespace mmt

#endif  // MMT_CORE_INTERFACE_MESH_H_
