// The surface measures on hand-made meshes, including defective ones: each defect is counted.
#include "core/measure/mesh_statistics.h"

#include <cmath>

#include "core/grid/label_volume.h"
#include "gtest/gtest.h"

namespace mmt {
namespace {

// A unit tetrahedron of region 1 in region 2, all faces outward from region 1.
InterfaceMesh Tetrahedron() {
  InterfaceMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.grid.resize(4);
  m.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  m.labels.assign(4, {1, 2});
  return m;
}

const RegionStatistics& Region(const SurfaceStatistics& s, int32_t label) {
  for (const RegionStatistics& r : s.regions) {
    if (r.label == label) return r;
  }
  static const RegionStatistics none;
  ADD_FAILURE() << "no region " << label;
  return none;
}

TEST(SurfaceStatistics, ClosedTetrahedron) {
  for (int threads : {1, 3}) {
    const SurfaceStatistics s = ComputeSurfaceStatistics(Tetrahedron(), threads);
    EXPECT_EQ(s.vertices, 4);
    EXPECT_EQ(s.triangles, 4);
    EXPECT_EQ(s.interfaces, 1);
    const RegionStatistics& inner = Region(s, 1);
    EXPECT_NEAR(inner.volume_mm3, 1.0 / 6.0, 1e-12);
    EXPECT_NEAR(inner.area_mm2, 1.5 + std::sqrt(3.0) / 2.0, 1e-12);
    EXPECT_NEAR(Region(s, 2).volume_mm3, -1.0 / 6.0, 1e-12);  // region 2 sees it inside out
    EXPECT_EQ(inner.open_edges + inner.nonmanifold_edges + inner.nonmanifold_vertices +
                  inner.inconsistent_edges,
              0);
  }
}

TEST(SurfaceStatistics, MissingFaceLeavesThreeOpenEdges) {
  InterfaceMesh m = Tetrahedron();
  m.triangles.pop_back();
  m.labels.pop_back();
  const RegionStatistics r = Region(ComputeSurfaceStatistics(m), 1);
  EXPECT_EQ(r.open_edges, 3);
}

TEST(SurfaceStatistics, FlippedFaceMakesInconsistentEdges) {
  InterfaceMesh m = Tetrahedron();
  std::swap(m.triangles[3][1], m.triangles[3][2]);
  EXPECT_EQ(Region(ComputeSurfaceStatistics(m), 1).inconsistent_edges, 3);
}

TEST(SurfaceStatistics, TwoTetrahedraSharingAnEdgeOrAVertex) {
  // A second tetrahedron of region 1 sharing edge (0, 1): four triangles on that edge.
  InterfaceMesh m = Tetrahedron();
  m.positions.push_back({0, -1, 0});
  m.positions.push_back({0, 0, -1});
  m.grid.resize(6);
  for (Triangle t : std::vector<Triangle>{{0, 4, 1}, {0, 1, 5}, {0, 5, 4}, {1, 4, 5}}) {
    m.triangles.push_back(t);
    m.labels.push_back({1, 2});
  }
  const RegionStatistics edge = Region(ComputeSurfaceStatistics(m, 2), 1);
  EXPECT_EQ(edge.nonmanifold_edges, 1);
  EXPECT_EQ(edge.open_edges, 0);
  // Sharing vertex 0 only: a pinch.
  InterfaceMesh p = Tetrahedron();
  p.positions.push_back({-1, 0, 0});
  p.positions.push_back({0, -1, 0});
  p.positions.push_back({0, 0, -1});
  p.grid.resize(7);
  // The point reflection of the first (orientation reversed back: outward too).
  for (Triangle t : std::vector<Triangle>{{0, 4, 5}, {0, 6, 4}, {0, 5, 6}, {4, 6, 5}}) {
    p.triangles.push_back(t);
    p.labels.push_back({1, 2});
  }
  const RegionStatistics pinch = Region(ComputeSurfaceStatistics(p, 2), 1);
  EXPECT_EQ(pinch.nonmanifold_vertices, 1);
  EXPECT_EQ(pinch.nonmanifold_edges, 0);
  EXPECT_EQ(pinch.open_edges, 0);
  EXPECT_NEAR(pinch.volume_mm3, 2.0 / 6.0, 1e-12);
}

TEST(SurfaceStatistics, BoxFacesBelongToTheirRegionOnly) {
  InterfaceMesh m = Tetrahedron();
  m.labels[0] = {1, kOutsideLabel};
  const SurfaceStatistics s = ComputeSurfaceStatistics(m);
  EXPECT_EQ(Region(s, 1).triangles, 4);
  EXPECT_EQ(Region(s, 2).triangles, 3);
  EXPECT_EQ(Region(s, 2).open_edges, 3);
  EXPECT_EQ(s.interfaces, 2);
}

}  // namespace
}  // namespace mmt
