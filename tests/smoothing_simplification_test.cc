// Smoothing and simplification keep every region closed, every interface shared once, no cracks,
// no degenerate, flipped or self-intersecting triangles, the region volumes, the junction
// curves and the box; a coupled volume mesh stays positive and seamless.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <random>
#include <set>

#include "absl/strings/str_format.h"
#include "core/execution_context.h"
#include "core/grid/phantom.h"
#include "core/measure/mesh_statistics.h"
#include "core/measure/triangle_shape.h"
#include "core/measure/volume_statistics.h"
#include "core/mesh_pipeline.h"
#include "core/refine/cost_order.h"
#include "core/refine/mesh_distance.h"
#include "core/refine/surface_simplification.h"
#include "core/refine/surface_smoothing.h"
#include "core/refine/surface_topology.h"
#include "core/refine/triangle_grid.h"
#include "core/refine/windowed_sinc.h"
#include "core/vec3.h"
#include "gtest/gtest.h"
#include "tests/cgal_checks.h"
#include "tests/test_support.h"
#include "tests/volume_support.h"

namespace mmt {
namespace {

using testing::CheckNoCrossings;
using testing::CheckNoSelfIntersection;

// Per region: how many edge-connected components its closed surface has, and how many of
// them enclose a negative signed volume (cavities; a component turned inside out too).
std::map<int32_t, std::pair<int, int>> ComponentSigns(const InterfaceMesh& mesh) {
  std::map<int32_t, std::pair<int, int>> out;
  for (const RegionSurface& r : ExtractRegionSurfaces(mesh)) {
    std::vector<int> parent(r.triangles.size());
    for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
    auto find = [&](int x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    std::map<std::pair<int32_t, int32_t>, int> first;
    for (size_t t = 0; t < r.triangles.size(); ++t) {
      for (int e = 0; e < 3; ++e) {
        const int32_t a = r.triangles[t][e], b = r.triangles[t][(e + 1) % 3];
        auto [it, fresh] = first.insert({{std::min(a, b), std::max(a, b)}, static_cast<int>(t)});
        if (!fresh) parent[find(static_cast<int>(t))] = find(it->second);
      }
    }
    std::map<int, double> volume;
    for (size_t t = 0; t < r.triangles.size(); ++t) {
      const Vec3 &a = r.positions[r.triangles[t][0]], &b = r.positions[r.triangles[t][1]],
                 &c = r.positions[r.triangles[t][2]];
      volume[find(static_cast<int>(t))] += Dot(a, Cross(b, c)) / 6.0;
    }
    auto& [count, negative] = out[r.label];
    for (const auto& [root, v] : volume) {
      ++count;
      negative += v < 0;
    }
  }
  return out;
}

struct Case {
  std::string name;
  LabelVolume volume;
  bool phantom;  // smooth anatomy-like regions (else i.i.d. random labels)
};

std::vector<Case> Cases() {
  std::vector<Case> cases;
  // Large enough that the ribs are more than a voxel thick (Release only: the sanitized suite
  // smooths and simplifies the 40 mouse in the tests below).
  if (!testing::kSanitizedBuild) cases.push_back({"mouse", MousePhantom(96).value(), true});
  cases.push_back({"spheres", SpheresPhantom(28, 4).value(), true});
  cases.push_back(
      {"random4", testing::RandomVolume({14, 13, 12}, {0, 1, 2, 3}, LabelType::kUint8, 5), false});
  cases.push_back(
      {"random8",
       testing::RandomVolume({13, 12, 11}, {0, 1, 2, 3, 4, 5, 6, 7}, LabelType::kUint8, 6), false});
  return cases;
}

MeshResult Mesh(const LabelVolume& v, bool volume = false) {
  MeshOptions o;
  o.volume = volume;
  ExecutionContext context;
  return MeshVolume(v, o, context).value();
}

// The label triples (or more) meeting along junction curves, and whether every curve is whole:
// no vertex ends a curve (exactly one feature edge).
struct Junctions {
  std::set<std::vector<int32_t>> meeting;
  int64_t curve_ends = 0;
};
Junctions JunctionsOf(const InterfaceMesh& m) {
  Junctions j;
  std::map<std::pair<int32_t, int32_t>, std::set<int32_t>> edge_labels;
  for (size_t t = 0; t < m.num_triangles(); ++t) {
    for (int e = 0; e < 3; ++e) {
      const int32_t a = m.triangles[t][e], b = m.triangles[t][(e + 1) % 3];
      auto& s = edge_labels[{std::min(a, b), std::max(a, b)}];
      s.insert(m.labels[t][0]);
      s.insert(m.labels[t][1]);
    }
  }
  for (const auto& [edge, labels] : edge_labels) {
    if (labels.size() >= 3) j.meeting.insert(std::vector<int32_t>(labels.begin(), labels.end()));
  }
  // Feature edges: not exactly two triangles of one interface.
  std::vector<int> features(m.num_vertices(), 0);
  std::map<std::pair<int32_t, int32_t>, std::pair<int, std::set<std::pair<int32_t, int32_t>>>> uses;
  for (size_t tr = 0; tr < m.num_triangles(); ++tr) {
    for (int e = 0; e < 3; ++e) {
      const int32_t a = m.triangles[tr][e], b = m.triangles[tr][(e + 1) % 3];
      auto& u = uses[{std::min(a, b), std::max(a, b)}];
      ++u.first;
      u.second.insert({m.labels[tr][0], m.labels[tr][1]});
    }
  }
  for (const auto& [edge, u] : uses) {
    if (!(u.first == 2 && u.second.size() == 1)) {
      ++features[edge.first];
      ++features[edge.second];
    }
  }
  for (int f : features) j.curve_ends += f == 1;
  return j;
}

// Box vertices on their box planes; "" when all are.
std::string CheckBoxVertices(const InterfaceMesh& m, const VolumeGeometry& g) {
  const BoxPlanes planes = MakeBoxPlanes(g);
  const double tol =
      1e-9 * (g.spacing[0] + g.spacing[1] + g.spacing[2]) * (g.dims[0] + g.dims[1] + g.dims[2]);
  for (size_t v = 0; v < m.num_vertices(); ++v) {
    const uint8_t mask = BoxMask(m.grid[v], g.dims);
    for (int a = 0; a < 3; ++a) {
      for (int side = 0; side < 2; ++side) {
        if (!(mask >> (2 * a + side) & 1)) continue;
        const double idx = side == 0 ? 0.0 : g.dims[a] - 1.0;
        const Vec3 on = g.IndexToPhysical(a == 0 ? idx : 0, a == 1 ? idx : 0, a == 2 ? idx : 0);
        const Vec3& n = planes.normal[a];
        const Vec3& p = m.positions[v];
        const double off = (p[0] - on[0]) * n[0] + (p[1] - on[1]) * n[1] + (p[2] - on[2]) * n[2];
        if (std::abs(off) > tol) return "vertex " + std::to_string(v) + " left its box plane";
      }
    }
  }
  return "";
}

// Each triangle's normal agrees with the raw surface's nearby: no folds.
std::string CheckNotFlipped(const InterfaceMesh& now, const InterfaceMesh& raw) {
  // Same connectivity (smoothing): compare triangle by triangle.
  if (now.num_triangles() != raw.num_triangles()) return "";
  for (size_t t = 0; t < now.num_triangles(); ++t) {
    auto normal = [](const InterfaceMesh& m, size_t t) {
      const auto& tri = m.triangles[t];
      const Vec3 &a = m.positions[tri[0]], &b = m.positions[tri[1]], &c = m.positions[tri[2]];
      const Vec3 u = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
                 w = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      return Vec3{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    };
    const Vec3 a = normal(now, t), b = normal(raw, t);
    if (!(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0))
      return "triangle " + std::to_string(t) + " flipped";
  }
  return "";
}

// `volume_tolerance`: relative, for the phantoms' regions.
void CheckEverything(const InterfaceMesh& now, const InterfaceMesh& raw, const Case& c,
                     const VolumeGeometry& g, const std::string& what, double volume_tolerance) {
  const std::string where = c.name + " " + what;
  EXPECT_EQ(testing::CheckRegionsClosed(now), "") << where;
  EXPECT_EQ(testing::CheckNoDuplicateFaces(now), "") << where;
  EXPECT_EQ(testing::CheckNoDuplicatePositions(now), "") << where;
  EXPECT_EQ(testing::CheckNoDegenerateTriangles(now), "") << where;
  EXPECT_EQ(testing::CheckLabelOrder(now), "") << where;
  EXPECT_EQ(CheckNotFlipped(now, raw), "") << where;
  EXPECT_EQ(CheckBoxVertices(now, g), "") << where;
  EXPECT_EQ(CheckNoSelfIntersection(now), "") << where;
  // Region volumes: within volume_tolerance on the phantoms; on random labels, whose regions are
  // all boundary, within the region's area times the largest move (half a voxel).
  const auto s0 = ComputeSurfaceStatistics(raw), s1 = ComputeSurfaceStatistics(now);
  ASSERT_EQ(s0.regions.size(), s1.regions.size()) << where;
  const double half_voxel = 0.5 * *std::min_element(g.spacing.begin(), g.spacing.end());
  for (size_t r = 0; r < s0.regions.size(); ++r) {
    const RegionStatistics &a = s0.regions[r], &b = s1.regions[r];
    ASSERT_EQ(a.label, b.label);
    const double tolerance =
        c.phantom ? volume_tolerance * std::abs(a.volume_mm3) : a.area_mm2 * half_voxel;
    EXPECT_NEAR(b.volume_mm3, a.volume_mm3, tolerance) << where << " region " << a.label;
  }
  const Junctions j0 = JunctionsOf(raw), j1 = JunctionsOf(now);
  EXPECT_EQ(j1.meeting, j0.meeting) << where << ": the regions meeting along curves changed";
  EXPECT_EQ(j1.curve_ends, 0) << where << ": a junction curve is broken";
}

TEST(Smoothing, TaubinKeepsEverything) {
  for (const Case& c : Cases()) {
    const MeshResult r = Mesh(c.volume);
    InterfaceMesh smoothed = r.surface;
    SmoothingOptions o;
    o.iterations = 10;
    o.method = SmoothingMethod::kTaubin;
    o.threads = 2;
    ExecutionContext context;
    ASSERT_TRUE(SmoothMeshes(r.mesh_geometry, o, context, &smoothed, nullptr, nullptr).ok());
    EXPECT_NE(std::memcmp(smoothed.positions.data(), r.surface.positions.data(),
                          smoothed.positions.size() * sizeof(Vec3)),
              0)
        << "nothing moved";
    CheckEverything(smoothed, r.surface, c, r.mesh_geometry, "after smoothing", 0.03);
  }
}

// The default method (windowed sinc) at 40 iterations, and on one thread the same positions.
TEST(Smoothing, SincKeepsEverything) {
  for (const Case& c : Cases()) {
    const MeshResult r = Mesh(c.volume);
    InterfaceMesh smoothed = r.surface, one = r.surface;
    SmoothingOptions o;
    o.iterations = 40;
    o.threads = 2;
    ExecutionContext context;
    ASSERT_TRUE(SmoothMeshes(r.mesh_geometry, o, context, &smoothed, nullptr, nullptr).ok());
    o.threads = 1;
    ASSERT_TRUE(SmoothMeshes(r.mesh_geometry, o, context, &one, nullptr, nullptr).ok());
    EXPECT_EQ(std::memcmp(smoothed.positions.data(), one.positions.data(),
                          smoothed.positions.size() * sizeof(Vec3)),
              0)
        << c.name << ": threads";
    EXPECT_NE(std::memcmp(smoothed.positions.data(), r.surface.positions.data(),
                          smoothed.positions.size() * sizeof(Vec3)),
              0)
        << "nothing moved";
    CheckEverything(smoothed, r.surface, c, r.mesh_geometry, "after sinc smoothing", 0.01);
    // Every vertex within the largest move of where it was extracted.
    const double max_move = MaxMoveMm(o, r.mesh_geometry);
    for (size_t v = 0; v < smoothed.num_vertices(); ++v) {
      ASSERT_LE(Norm(Sub(smoothed.positions[v], r.surface.positions[v])), max_move * (1 + 1e-12))
          << v;
    }
  }
}

TEST(Smoothing, LaplacianShrinksButKeepsTheStructure) {
  const Case c{"mouse", MousePhantom(40).value(), true};
  const MeshResult r = Mesh(c.volume);
  InterfaceMesh smoothed = r.surface;
  SmoothingOptions o;
  o.iterations = 5;
  o.method = SmoothingMethod::kLaplacian;
  ExecutionContext context;
  ASSERT_TRUE(SmoothMeshes(r.mesh_geometry, o, context, &smoothed, nullptr, nullptr).ok());
  EXPECT_EQ(testing::CheckRegionsClosed(smoothed), "");
  EXPECT_EQ(CheckBoxVertices(smoothed, r.mesh_geometry), "");
  EXPECT_EQ(CheckNotFlipped(smoothed, r.surface), "");
}

TEST(Simplification, TenPercentKeepsEverything) {
  for (const Case& c : Cases()) {
    const MeshResult r = Mesh(c.volume);
    SimplifyOptions o;
    o.fractions = {0.1};
    ExecutionContext context;
    const auto levels = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 2).value();
    ASSERT_EQ(levels.size(), 1u);
    const InterfaceMesh& s = levels[0].mesh;
    // The phantoms get there; i.i.d. labels, nearly all junction curves and corners, only part
    // of the way.
    if (c.phantom) {
      EXPECT_LE(s.num_triangles(), r.surface.num_triangles() / 10 + 1) << c.name;
    } else {
      EXPECT_LE(s.num_triangles(), r.surface.num_triangles() * 6 / 10) << c.name;
    }
    // Quadric collapses do not preserve volume as such; the mouse's ribs, a voxel thin, lose
    // the most (3.2 %).
    CheckEverything(s, r.surface, c, r.mesh_geometry, "after simplifying to 10 %", 0.05);
    // The min-angle rule: no triangle below 5 degrees unless one of the input's was.
    const double before = ComputeTriangleShape(r.surface).min_angle_deg;
    EXPECT_GE(ComputeTriangleShape(s).min_angle_deg, std::min(5.0, before) - 1e-9) << c.name;
  }
}

// Issue 14's report: FE meshing of i.i.d. random 16^3 labels simplified to 10 % and 2 % failed.
// No surfaces crossed (CGAL); a small component of region 1 had turned inside out. Every level,
// several volumes: the components and their volumes' signs as extracted, closed, no region's
// surface meets itself, no two triangles of the whole mesh cross.
TEST(Simplification, RandomLabelsStayIntersectionFreeAtTenAndTwoPercent) {
  for (int labels : {4, 8}) {
    for (uint64_t seed = 1; seed <= (labels == 4 ? 2u : 1u); ++seed) {
      // `mmt phantom random --size 16` (seed 1, 4 labels) is the reported volume; seed 2 also
      // turned a component inside out.
      const MeshResult r = Mesh(RandomPhantom(16, labels, seed).value());
      SimplifyOptions o;
      o.fractions = {0.1, 0.02};
      ExecutionContext context;
      const auto levels = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 2).value();
      ASSERT_EQ(levels.size(), 2u);
      const std::string where = absl::StrFormat("%d labels, seed %d", labels, seed);
      EXPECT_EQ(CheckNoCrossings(r.surface), "") << where << " extracted";
      const auto signs = ComponentSigns(r.surface);
      for (const SimplifyLevel& l : levels) {
        // No component turned inside out (seed 1, 4 labels: region 1 had one, a tetrahedron
        // that TetGen could not fill).
        EXPECT_EQ(ComponentSigns(l.mesh), signs) << where << " " << l.fraction;
        EXPECT_EQ(testing::CheckRegionsClosed(l.mesh), "") << where << " " << l.fraction;
        EXPECT_EQ(CheckNoSelfIntersection(l.mesh), "") << where << " " << l.fraction;
        EXPECT_EQ(CheckNoCrossings(l.mesh), "") << where << " " << l.fraction;
      }
    }
  }
}

// The pair tests' proofs (a common vertex's fan embedded, projections apart) also decide on
// smoothed surfaces, whose box faces hold coplanar triangles a rounding off their plane, where
// the exact test refuses some pairs that lie apart: no two triangles may cross, for any thread
// count.
TEST(Simplification, SmoothedMouseStaysIntersectionFreeForAnyThreadCount) {
  const MeshResult r = Mesh(MousePhantom(40).value());
  InterfaceMesh smoothed = r.surface;
  SmoothingOptions so;
  so.iterations = 3;
  so.threads = 2;
  ExecutionContext context;
  ASSERT_TRUE(SmoothMeshes(r.mesh_geometry, so, context, &smoothed, nullptr, nullptr).ok());
  SimplifyOptions o;
  o.fractions = {0.3, 0.1};
  const auto one = SimplifyInterfaceMesh(smoothed, r.mesh_geometry, o, context, 1).value();
  const auto two = SimplifyInterfaceMesh(smoothed, r.mesh_geometry, o, context, 2).value();
  ASSERT_EQ(one.size(), 2u);
  for (size_t l = 0; l < one.size(); ++l) {
    const InterfaceMesh& m = one[l].mesh;
    EXPECT_LE(m.num_triangles(), smoothed.num_triangles() * o.fractions[l] + 1) << l;
    EXPECT_EQ(testing::CheckRegionsClosed(m), "") << l;
    EXPECT_EQ(CheckNoSelfIntersection(m), "") << l;
    EXPECT_EQ(CheckNoCrossings(m), "") << l;
    EXPECT_EQ(CheckBoxVertices(m, r.mesh_geometry), "") << l;
    ASSERT_EQ(m.num_triangles(), two[l].mesh.num_triangles()) << l;
    EXPECT_EQ(std::memcmp(m.positions.data(), two[l].mesh.positions.data(),
                          m.positions.size() * sizeof(Vec3)),
              0)
        << l;
    EXPECT_EQ(m.triangles, two[l].mesh.triangles) << l;
    EXPECT_EQ(m.labels, two[l].mesh.labels) << l;
  }
}

TEST(Simplification, HausdorffDistanceAtMostOneVoxelOnTheMouse) {
  const LabelVolume v = MousePhantom(96).value();
  const MeshResult r = Mesh(v);
  SimplifyOptions o;
  o.fractions = {0.1};
  ExecutionContext context;
  const auto levels = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 2).value();
  const double voxel = *std::min_element(v.geometry().spacing.begin(), v.geometry().spacing.end());
  const double h = HausdorffDistance(r.surface, levels[0].mesh, 4, 2);
  EXPECT_LE(h, voxel) << "Hausdorff " << h << " mm, voxel " << voxel << " mm";
  EXPECT_GT(h, 0.0);
}

TEST(Simplification, LevelsOfDetailFromOneRunAndAnyThreadCount) {
  const MeshResult r = Mesh(MousePhantom(48).value());
  SimplifyOptions o;
  o.fractions = {0.05, 0.5, 0.2};
  ExecutionContext context;
  const auto one = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 1).value();
  const auto two = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 2).value();
  ASSERT_EQ(one.size(), 3u);
  const size_t n = r.surface.num_triangles();
  for (size_t l = 0; l < 3; ++l) {
    EXPECT_EQ(one[l].fraction, o.fractions[l]);  // in the order asked for
    EXPECT_LE(one[l].mesh.num_triangles(),
              static_cast<size_t>(std::llround(o.fractions[l] * n)) + 1);
    EXPECT_GE(one[l].mesh.num_triangles(), static_cast<size_t>(0.9 * o.fractions[l] * n));
    ASSERT_EQ(one[l].mesh.num_triangles(), two[l].mesh.num_triangles());
    EXPECT_EQ(std::memcmp(one[l].mesh.positions.data(), two[l].mesh.positions.data(),
                          one[l].mesh.positions.size() * sizeof(Vec3)),
              0);
    EXPECT_EQ(std::memcmp(one[l].mesh.triangles.data(), two[l].mesh.triangles.data(),
                          one[l].mesh.triangles.size() * sizeof(Triangle)),
              0);
  }
}

TEST(Simplification, TriangleCountsAndFractionsFromOneRun) {
  const MeshResult r = Mesh(MousePhantom(40).value());
  const int64_t n = static_cast<int64_t>(r.surface.num_triangles());
  SimplifyOptions o;
  o.fractions = {0.5};
  o.target_triangles = {n / 10, n / 4};
  ExecutionContext context;
  const auto one = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 1).value();
  const auto two = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 2).value();
  ASSERT_EQ(one.size(), 3u);
  EXPECT_EQ(one[0].fraction, 0.5);
  EXPECT_EQ(one[0].target_triangles, 0);
  for (size_t l = 1; l < 3; ++l) {
    const int64_t target = o.target_triangles[l - 1];
    EXPECT_EQ(one[l].target_triangles, target);
    EXPECT_LE(static_cast<int64_t>(one[l].mesh.num_triangles()), target);
    EXPECT_GE(static_cast<int64_t>(one[l].mesh.num_triangles()), target * 9 / 10);
    EXPECT_EQ(testing::CheckRegionsClosed(one[l].mesh), "");
  }
  for (size_t l = 0; l < 3; ++l) {
    ASSERT_EQ(one[l].mesh.num_triangles(), two[l].mesh.num_triangles());
    EXPECT_EQ(std::memcmp(one[l].mesh.positions.data(), two[l].mesh.positions.data(),
                          one[l].mesh.positions.size() * sizeof(Vec3)),
              0);
  }
  // The same run asked by fraction alone gives the same 0.5 level: levels come from one run.
  SimplifyOptions f;
  f.fractions = {0.5};
  const auto alone = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, f, context, 2).value();
  ASSERT_EQ(alone[0].mesh.num_triangles(), one[0].mesh.num_triangles());
  EXPECT_EQ(std::memcmp(alone[0].mesh.positions.data(), one[0].mesh.positions.data(),
                        one[0].mesh.positions.size() * sizeof(Vec3)),
            0);
  o.target_triangles = {0};
  EXPECT_EQ(SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(TriangleShape, AnglesOfKnownTriangles) {
  InterfaceMesh m;
  const double h = std::sqrt(3.0) / 2;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0.5, h, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  m.triangles = {{0, 1, 2}, {3, 4, 5}};  // equilateral; right isosceles
  m.labels = {{0, 1}, {0, 1}};
  const TriangleShape s = ComputeTriangleShape(m);
  EXPECT_NEAR(s.min_angle_deg, 45.0, 1e-9);
  EXPECT_NEAR(s.min_angle_p1_deg, 45.0, 1e-9);  // the smallest of 2: rank 1
  EXPECT_NEAR(s.min_angle_median_deg, 45.0, 1e-9);
  EXPECT_NEAR(s.max_angle_deg, 90.0, 1e-9);
  EXPECT_NEAR(SmallestAngleDeg({0, 0, 0}, {1, 0, 0}, {0.5, h, 0}), 60.0, 1e-9);
  EXPECT_EQ(ComputeTriangleShape(InterfaceMesh{}).min_angle_deg, 0.0);
}

TEST(Simplification, ErrorBoundAndCancellation) {
  const MeshResult r = Mesh(MousePhantom(40).value());
  SimplifyOptions o;
  o.max_error_mm = 0.05;
  ExecutionContext context;
  const auto levels = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context).value();
  ASSERT_EQ(levels.size(), 1u);
  EXPECT_LE(levels[0].max_error_mm, 0.05);
  EXPECT_LT(levels[0].mesh.num_triangles(), r.surface.num_triangles());
  ExecutionContext cancelled;
  cancelled.Cancel();
  o.fractions = {0.1};
  EXPECT_EQ(SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, cancelled).status().code(),
            absl::StatusCode::kCancelled);
  SmoothingOptions so;
  so.iterations = 3;
  InterfaceMesh copy = r.surface;
  EXPECT_EQ(SmoothMeshes(r.mesh_geometry, so, cancelled, &copy, nullptr, nullptr).code(),
            absl::StatusCode::kCancelled);
}

TEST(CoupledSmoothing, VolumeStaysPositiveConformingAndSeamless) {
  for (bool pure : {false, true}) {
    MeshOptions mo;
    mo.volume = true;
    mo.pure_tets = pure;
    ExecutionContext context;
    MeshResult r = MeshVolume(MousePhantom(40).value(), mo, context).value();
    MeshResult one = r;
    SmoothingOptions o;
    o.iterations = 10;
    o.threads = 2;
    SmoothingReport report;
    ASSERT_TRUE(SmoothMeshes(r.mesh_geometry, o, context, &r.surface, &r.volume, &report).ok());
    // One thread: the same positions, both meshes.
    o.threads = 1;
    ASSERT_TRUE(
        SmoothMeshes(one.mesh_geometry, o, context, &one.surface, &one.volume, nullptr).ok());
    EXPECT_EQ(std::memcmp(r.surface.positions.data(), one.surface.positions.data(),
                          r.surface.positions.size() * sizeof(Vec3)),
              0)
        << pure << ": threads";
    EXPECT_EQ(std::memcmp(r.volume.positions.data(), one.volume.positions.data(),
                          r.volume.positions.size() * sizeof(Vec3)),
              0)
        << pure << ": threads";
    o.threads = 2;
    const LabelSet excluded({0});
    EXPECT_EQ(testing::CheckConformity(r.volume, r.mesh_geometry, excluded), "") << pure;
    // Every interface face is still the surface's, and the region volumes agree. With prisms
    // and pyramids, a quad on an interface is bilinear in the volume and two triangles in the
    // surface: once smoothing warps it, the two differ by the sliver between them, half the
    // tetrahedron of the quad's corners.
    EXPECT_EQ(testing::CheckAgreesWithSurface(r.volume, r.surface, excluded, pure ? 1e-9 : 1.0), "")
        << pure;
    if (!pure) {
      std::map<int32_t, double> sliver;
      for (size_t q = 0; q < r.volume.face_quads.size(); ++q) {
        Vec3 p[4];
        for (int k = 0; k < 4; ++k) p[k] = r.volume.positions[r.volume.face_quads[q][k]];
        const double half_tet = std::abs(CellVolume6(CellKind::kTet, p)) / 12.0;
        for (int32_t label : r.volume.face_quad_labels[q]) sliver[label] += half_tet;
      }
      const VolumeStatistics cells = ComputeVolumeStatistics(r.volume);
      const SurfaceStatistics faces = ComputeSurfaceStatistics(r.surface);
      for (const VolumeRegionStatistics& region : cells.regions) {
        double enclosed = 0;
        for (const RegionStatistics& f : faces.regions) {
          if (f.label == region.label) enclosed = f.volume_mm3;
        }
        EXPECT_LE(std::abs(region.volume_mm3 - enclosed), sliver[region.label] + 1e-9 * enclosed)
            << "region " << region.label;
      }
    }
    for (size_t c = 0; c < r.volume.tets.size(); ++c) {
      Vec3 p[4];
      for (int k = 0; k < 4; ++k) p[k] = r.volume.positions[r.volume.tets[c][k]];
      ASSERT_GT(CellVolume6(CellKind::kTet, p), 0.0) << "tet " << c;
    }
    for (size_t c = 0; c < r.volume.pyramids.size(); ++c) {
      Vec3 p[5];
      for (int k = 0; k < 5; ++k) p[k] = r.volume.positions[r.volume.pyramids[c][k]];
      ASSERT_GT(CellVolume6(CellKind::kPyramid, p), 0.0) << "pyramid " << c;
    }
    for (size_t c = 0; c < r.volume.prisms.size(); ++c) {
      Vec3 p[6];
      for (int k = 0; k < 6; ++k) p[k] = r.volume.positions[r.volume.prisms[c][k]];
      ASSERT_GT(CellVolume6(CellKind::kPrism, p), 0.0) << "prism " << c;
    }
    EXPECT_EQ(testing::CheckRegionsClosed(r.surface), "");
  }
}

// Concentric spheres of `radii` (voxels, decreasing) about the centre of an n^3 box of 1 mm
// voxels: label j + 1 inside sphere j.
LabelVolume NestedSpheres(int64_t n, const std::vector<double>& radii) {
  VolumeGeometry g;
  g.dims = {n, n, n};
  const double c = 0.5 * (n - 1);
  return testing::MakeVolume(g, LabelType::kUint8, [&](int64_t i, int64_t j, int64_t k) {
    const double r = std::sqrt((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c));
    int32_t label = 0;
    for (double radius : radii) label += r < radius;
    return label;
  });
}

// Fidelity of the interface between labels j and j + 1 to the sphere of radius r about c.
struct SphereFidelity {
  double mean_angle_deg = 0;  // area-weighted, triangle normal against the sphere's normal
  double p95_angle_deg = 0;   // area-weighted 95th percentile
  double rms_radial = 0;      // over the interface's vertices, voxels
  double volume = 0;          // enclosed by the interface, mm^3
};
SphereFidelity MeasureSphere(const InterfaceMesh& m, int32_t inner_label, const Vec3& c, double r) {
  SphereFidelity f;
  std::vector<std::pair<double, double>> angle_area;
  std::set<int32_t> vertices;
  double area = 0, volume6 = 0;
  for (size_t t = 0; t < m.num_triangles(); ++t) {
    if (!(m.labels[t][0] == inner_label - 1 && m.labels[t][1] == inner_label)) continue;
    const Triangle& tri = m.triangles[t];
    const Vec3 &a = m.positions[tri[0]], &b = m.positions[tri[1]], &d = m.positions[tri[2]];
    const Vec3 n = Cross(Sub(b, a), Sub(d, a));
    const double len = Norm(n);
    const Vec3 centroid = Scale(Add(Add(a, b), d), 1.0 / 3);
    const Vec3 radial = Unit(Sub(centroid, c));
    const double cosine = std::clamp(std::abs(Dot(n, radial)) / len, 0.0, 1.0);
    angle_area.push_back({std::acos(cosine) * 180 / M_PI, 0.5 * len});
    area += 0.5 * len;
    volume6 += Dot(Sub(a, c), Cross(Sub(b, c), Sub(d, c)));
    for (int32_t v : tri) vertices.insert(v);
  }
  for (const auto& [angle, a] : angle_area) f.mean_angle_deg += angle * a / area;
  std::sort(angle_area.begin(), angle_area.end());
  double so_far = 0;
  for (const auto& [angle, a] : angle_area) {
    so_far += a;
    if (so_far >= 0.95 * area) {
      f.p95_angle_deg = angle;
      break;
    }
  }
  double sum2 = 0;
  for (int32_t v : vertices) {
    const double e = Norm(Sub(m.positions[v], c)) - r;
    sum2 += e * e;
  }
  f.rms_radial = std::sqrt(sum2 / vertices.size());
  f.volume = std::abs(volume6) / 6;
  return f;
}

TEST(Smoothing, SincRemovesTheStaircaseOfNestedSpheres) {
  const int64_t n = 80;
  const std::vector<double> radii = {38.4, 28.8, 19.2};
  const MeshResult r = Mesh(NestedSpheres(n, radii));
  const Vec3 c = {0.5 * (n - 1), 0.5 * (n - 1), 0.5 * (n - 1)};
  // The goals at the default 20 iterations (the default pass band of 0.002 before gave
  // 2.7-2.9 degrees there), and they hold with more iterations too.
  for (int iterations : {20, 40}) {
    InterfaceMesh smoothed = r.surface;
    SmoothingOptions o;
    o.iterations = iterations;
    o.threads = 2;
    ExecutionContext context;
    ASSERT_TRUE(SmoothMeshes(r.mesh_geometry, o, context, &smoothed, nullptr, nullptr).ok());
    for (size_t s = 0; s < radii.size(); ++s) {
      const SphereFidelity raw = MeasureSphere(r.surface, static_cast<int32_t>(s + 1), c, radii[s]);
      const SphereFidelity f = MeasureSphere(smoothed, static_cast<int32_t>(s + 1), c, radii[s]);
      const std::string where = absl::StrFormat(
          "%d iterations, radius %g: mean %.2f deg (raw %.1f), p95 %.2f, rms %.3f (raw %.3f), "
          "volume %+.3f %%",
          iterations, radii[s], f.mean_angle_deg, raw.mean_angle_deg, f.p95_angle_deg, f.rms_radial,
          raw.rms_radial, 100 * (f.volume / raw.volume - 1));
      // The raw staircase fails every one of these: the test measures the smoothing.
      EXPECT_GT(raw.mean_angle_deg, 20.0) << where;
      EXPECT_GT(raw.rms_radial, 0.2) << where;
      EXPECT_NEAR(f.volume, raw.volume, 0.003 * raw.volume) << where;
      EXPECT_LE(f.mean_angle_deg, 1.5) << where;
      EXPECT_LE(f.p95_angle_deg, 4.0) << where;
      EXPECT_LE(f.rms_radial, 0.1) << where;
    }
  }
}

// The default filter: affine, a pass band that widens with the degree, and a stop band at
// the staircase once the degree allows one.
TEST(WindowedSinc, DefaultFilterStopsTheStaircase) {
  double last = 0;
  for (int n : {1, 2, 5, 10, 20, 40, 60, 100, 200}) {
    const double pb = DefaultPassBand(n);
    EXPECT_GE(pb, kSincMinPassBand) << n;
    EXPECT_LT(pb, kSincStopBand) << n;
    EXPECT_GE(pb, last) << n;
    last = pb;
    const std::vector<double> c = WindowedSincCoefficients(n, pb).value();
    double sum = 0;
    for (double x : c) sum += x;
    EXPECT_NEAR(sum, 1.0, 1e-14) << n;
    EXPECT_NEAR(WindowedSincResponse(c, 0), 1.0, 1e-12) << n;
    if (n >= 40) {
      EXPECT_LE(WindowedSincResponse(c, kSincStopBand), kSincStopGain + 1e-9) << n;
      // The stop band stays there (no shift by a ripple: |f| small up to k = 2).
      for (double k = 2 * kSincStopBand; k <= 2; k += 0.01) {
        EXPECT_LE(std::abs(WindowedSincResponse(c, k)), 0.06) << n << " " << k;
      }
      EXPECT_GE(WindowedSincResponse(c, 1e-3), 0.9) << n;  // shapes pass
    }
  }
  EXPECT_FALSE(WindowedSincCoefficients(20, 0).ok());
  EXPECT_FALSE(WindowedSincCoefficients(0, 0.01).ok());
}

// AnalyseTopology against an edge map built from scratch: every vertex's distinct neighbours in
// increasing order, its role from its feature edges (not exactly two triangles of one label
// pair), a curve vertex's two feature neighbours in increasing order, the feature edge count and
// the box masks, for any thread count (on phantoms, random labels and a simplified mesh, whose
// non-manifold junctions and long fans the sinc filter and the simplifier both rely on).
TEST(SurfaceTopology, MatchesAnEdgeMap) {
  std::vector<std::pair<std::string, InterfaceMesh>> meshes;
  std::vector<VolumeGeometry> geometries;
  for (const Case& c : Cases()) {
    if (c.name == "mouse") continue;  // the others suffice, and quickly
    MeshResult r = Mesh(c.volume);
    geometries.push_back(r.mesh_geometry);
    meshes.push_back({c.name, r.surface});
  }
  if (!testing::kSanitizedBuild) {  // seconds in Release; the sanitized suites have the rest
    MeshResult r = Mesh(MousePhantom(40).value());
    SimplifyOptions o;
    o.fractions = {0.2};
    ExecutionContext context;
    const auto levels = SimplifyInterfaceMesh(r.surface, r.mesh_geometry, o, context, 2).value();
    ASSERT_EQ(levels.size(), 1u);
    geometries.push_back(r.mesh_geometry);
    meshes.push_back({"mouse 40 simplified", levels[0].mesh});
    geometries.push_back(r.mesh_geometry);
    meshes.push_back({"mouse 40", r.surface});
  }
  for (size_t i = 0; i < meshes.size(); ++i) {
    const auto& [name, m] = meshes[i];
    const std::array<int64_t, 3>& dims = geometries[i].dims;
    std::map<std::pair<int32_t, int32_t>, std::pair<int, std::set<LabelPair>>> uses;
    for (size_t t = 0; t < m.num_triangles(); ++t) {
      for (int e = 0; e < 3; ++e) {
        const int32_t a = m.triangles[t][e], b = m.triangles[t][(e + 1) % 3];
        auto& u = uses[{std::min(a, b), std::max(a, b)}];
        ++u.first;
        u.second.insert(m.labels[t]);
      }
    }
    std::vector<std::set<int32_t>> neighbours(m.num_vertices()), features(m.num_vertices());
    int64_t feature_edges = 0;
    for (const auto& [edge, u] : uses) {
      neighbours[edge.first].insert(edge.second);
      neighbours[edge.second].insert(edge.first);
      if (!(u.first == 2 && u.second.size() == 1)) {
        features[edge.first].insert(edge.second);
        features[edge.second].insert(edge.first);
        ++feature_edges;
      }
    }
    for (int threads : {1, 3}) {
      const SurfaceTopology t = AnalyseTopology(m, dims, threads);
      EXPECT_EQ(t.feature_edges, feature_edges) << name;
      ASSERT_EQ(t.neighbour_start.size(), m.num_vertices() + 1) << name;
      int64_t wrong = 0;
      for (size_t v = 0; v < m.num_vertices(); ++v) {
        const std::vector<int32_t> got(t.neighbours.begin() + t.neighbour_start[v],
                                       t.neighbours.begin() + t.neighbour_start[v + 1]);
        const std::vector<int32_t> want(neighbours[v].begin(), neighbours[v].end());
        const size_t f = features[v].size();
        const VertexRole role =
            f == 0 ? VertexRole::kPatch : f == 2 ? VertexRole::kCurve : VertexRole::kCorner;
        bool ok = got == want && t.role[v] == role && t.box[v] == BoxMask(m.grid[v], dims);
        if (role == VertexRole::kCurve) {
          ok = ok && t.curve_neighbours[v][0] == *features[v].begin() &&
               t.curve_neighbours[v][1] == *features[v].rbegin();
        }
        wrong += !ok;
      }
      EXPECT_EQ(wrong, 0) << name << ", " << threads << " threads";
    }
  }
}


// The grid behind the simplifier's intersection test reports every entry whose (float) box
// overlaps a query exactly once, built or added, also when entries and queries start exactly on,
// or one float step beside, cell boundaries (where the reporting rule's cell starts decide).
TEST(TriangleGrid, ReportsEachOverlappingEntryOnce) {
  std::mt19937 rng(7);
  // Cells 0.25 wide from a binary origin: the boundaries are floats, and CellOf is exact there.
  const double cell = 0.25;
  const Vec3 origin{0.5, 0.75, 1.0};
  // A float near a cell boundary (on it, or one float step either side), or anywhere.
  auto target = [&](int axis) {
    const float x = static_cast<float>(origin[axis] + static_cast<double>(rng() % 13) * cell);
    switch (rng() % 4) {
      case 0: return x;
      case 1: return std::nextafter(x, -1e30f);
      case 2: return std::nextafter(x, 1e30f);
      default: return x + static_cast<float>(cell * static_cast<double>(rng() % 1000) / 1000.0);
    }
  };
  // A box whose entry (Entry::Of pads it outwards, then rounds to float) starts at a target.
  auto entry_box = [&] {
    Box3 b;
    for (int k = 0; k < 3; ++k) {
      const double lo = target(k);
      b.hi[k] = lo + cell * static_cast<double>(rng() % 3000) / 1000.0;
      // lo' - 1e-6 (lo' + hi) = lo, all positive.
      b.lo[k] = std::min((lo + 1e-6 * b.hi[k]) / (1.0 - 1e-6), b.hi[k]);
    }
    return b;
  };
  auto query_box = [&] {
    Box3 b;
    for (int k = 0; k < 3; ++k) {
      b.lo[k] = target(k);
      b.hi[k] = b.lo[k] + cell * static_cast<double>(rng() % 3000) / 1000.0;
    }
    return TriangleGrid::FloatBounds(b);
  };
  std::vector<int32_t> ids;
  std::vector<Box3> boxes;
  std::vector<TriangleGrid::Entry> all;
  for (int32_t i = 0; i < 400; ++i) {
    ids.push_back(i);
    boxes.push_back(entry_box());
    all.push_back(TriangleGrid::Entry::Of(i, boxes.back()));
  }
  int on_boundary = 0;
  for (const TriangleGrid::Entry& e : all) {
    for (int k = 0; k < 3; ++k) {
      const double c = (e.lo[k] - origin[k]) / cell;
      on_boundary += c == std::floor(c);
    }
  }
  ASSERT_GT(on_boundary, 100);  // the case that matters is there
  TriangleGrid grid;
  const Box3 bounds{origin, {origin[0] + 3.0, origin[1] + 3.0, origin[2] + 3.0}};
  grid.Build(bounds, cell, 1 << 20, ids, boxes);
  for (int32_t i = 400; i < 600; ++i) {
    const Box3 b = entry_box();
    grid.Add(i, b);
    all.push_back(TriangleGrid::Entry::Of(i, b));
  }
  for (int q = 0; q < 3000; ++q) {
    const Box3 query = query_box();
    std::vector<int> count(all.size(), 0);
    grid.ForEach(query, [&](const TriangleGrid::Entry& e) { ++count[e.id]; });
    for (size_t i = 0; i < all.size(); ++i) {
      ASSERT_EQ(count[i], all[i].Overlaps(query) ? 1 : 0) << "query " << q << ", entry " << i;
    }
  }
}

// The simplifier's order of candidates: the radix sort gives std::stable_sort's order by (cost,
// scatter), with many equal costs (flat parts: 0), equal costs and scatters, subnormal, huge and
// infinite costs, and digits every key shares.
TEST(CostOrder, SameOrderAsStableSort) {
  std::mt19937 rng(11);
  for (int round = 0; round < 6; ++round) {
    std::vector<CostKey> keys;
    const int n = round == 0 ? 1 : round == 1 ? 2 : 20000;
    for (int i = 0; i < n; ++i) {
      const uint32_t kind = rng() % 6, r = rng();
      const double cost = kind == 0   ? 0.0
                          : kind == 1 ? static_cast<double>(r % 4) * 0.125
                          : kind == 2 ? std::ldexp(static_cast<double>(r), -1074 + int(r % 30))
                          : kind == 3 ? std::numeric_limits<double>::infinity()
                          : kind == 4 ? std::ldexp(static_cast<double>(r), int(r % 900))
                                      : static_cast<double>(r) / 4294967296.0;
      // Round 3: one scatter for all (its digits are trivial); else few or many values.
      const uint32_t scatter = round == 3 ? 77u : round == 4 ? rng() % 3 : rng();
      keys.push_back({round == 5 ? 0.5 : cost, scatter, i});
    }
    std::vector<CostKey> expected = keys, scratch;
    std::stable_sort(expected.begin(), expected.end(), [](const CostKey& a, const CostKey& b) {
      return a.cost != b.cost ? a.cost < b.cost : a.scatter < b.scatter;
    });
    SortByCost(&keys, &scratch);
    ASSERT_EQ(keys.size(), expected.size());
    for (size_t i = 0; i < keys.size(); ++i) {
      ASSERT_EQ(keys[i].index, expected[i].index) << "round " << round << ", place " << i;
    }
  }
}

}  // namespace
}  // namespace mmt
