// The FE mesh (TetGen on the simplified surface): positive tetrahedra, conforming faces, the
// surface's triangles exactly as its boundary and interfaces, region volumes and components
// as the surface's, a clear error for a surface that cannot be meshed, threads-independence;
// the surface shaping before it keeps every surface guarantee.

#include <algorithm>
#include <filesystem>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <random>
#include <set>
#include <string>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "core/execution_context.h"
#include "core/fe/fe_stage.h"
#include "core/fe/sliver_flips.h"
#include "core/fe/surface_shaping.h"
#include "core/fe/tetrahedral_mesher.h"
#include "core/fe/wedge_opening.h"
#include "core/grid/label_set.h"
#include "core/grid/phantom.h"
#include "core/io/image_io.h"
#include "core/measure/volume_statistics.h"
#include "core/mesh_pipeline.h"
#include "core/measure/triangle_shape.h"
#include "core/refine/mesh_distance.h"
#include "core/refine/surface_simplification.h"
#include "core/vec3.h"
#include "gtest/gtest.h"
#include "tests/cgal_checks.h"
#include "tests/test_support.h"
#include "tests/volume_support.h"

// TetGen's exact predicates, as the sliver pass uses them (exactinit).
#define TETLIBRARY
#include <tetgen.h>

namespace mmt {
namespace {

struct Level {
  std::string name;
  InterfaceMesh mesh;
};

// The volume's surface simplified to each fraction.
std::vector<Level> Levels(const std::string& name, const LabelVolume& volume,
                          const std::vector<double>& fractions) {
  MeshOptions o;
  o.threads = 2;
  ExecutionContext context;
  MeshResult r = MeshVolume(volume, o, context).value();
  SimplifyOptions s;
  s.fractions = fractions;
  std::vector<SimplifyLevel> levels =
      SimplifyInterfaceMesh(r.surface, r.mesh_geometry, s, context, 2).value();
  std::vector<Level> out;
  for (SimplifyLevel& l : levels) {
    out.push_back({absl::StrFormat("%s at %g", name, l.fraction), std::move(l.mesh)});
  }
  return out;
}

std::array<int32_t, 3> Sorted3(int32_t a, int32_t b, int32_t c) {
  std::array<int32_t, 3> k = {a, b, c};
  std::sort(k.begin(), k.end());
  return k;
}
std::array<int32_t, 3> Canonical3(std::array<int32_t, 3> c) {
  std::rotate(c.begin(), std::min_element(c.begin(), c.end()), c.end());
  return c;
}

// Outward faces of a positive tetrahedron (this library's convention).
std::array<std::array<int32_t, 3>, 4> OutwardFaces(const Tetrahedron& v) {
  return {{{v[1], v[2], v[3]}, {v[0], v[3], v[2]}, {v[0], v[1], v[3]}, {v[0], v[2], v[1]}}};
}

// Every tetrahedron positive and of a meshed region; every face on two tetrahedra with opposite
// orientations, or on one and then a listed face with that tetrahedron's region on the side
// its label pair says; every listed face between two meshed regions on two tetrahedra, with
// the regions on the right sides. "" when all hold.
std::string CheckFeConformity(const VolumeMesh& m, const LabelSet& excluded) {
  for (size_t t = 0; t < m.tets.size(); ++t) {
    const Tetrahedron& v = m.tets[t];
    if (!(testing::Tet6(m.positions[v[0]], m.positions[v[1]], m.positions[v[2]],
                        m.positions[v[3]]) > 0)) {
      return absl::StrFormat("tetrahedron %d is not positively oriented", t);
    }
    if (excluded.Contains(m.tet_regions[t])) return "a tetrahedron of an excluded region";
  }
  // Sorted face -> (outward cycle, region) of the tetrahedra on it.
  absl::flat_hash_map<std::array<int32_t, 3>,
                      std::vector<std::pair<std::array<int32_t, 3>, int32_t>>>
      faces;
  for (size_t t = 0; t < m.tets.size(); ++t) {
    for (const auto& f : OutwardFaces(m.tets[t])) {
      faces[Sorted3(f[0], f[1], f[2])].push_back({Canonical3(f), m.tet_regions[t]});
    }
  }
  std::map<std::array<int32_t, 3>, std::pair<std::array<int32_t, 3>, LabelPair>> listed;
  for (size_t t = 0; t < m.face_triangles.size(); ++t) {
    const Triangle& f = m.face_triangles[t];
    if (!listed
             .emplace(Sorted3(f[0], f[1], f[2]),
                      std::make_pair(Canonical3(f), m.face_triangle_labels[t]))
             .second) {
      return "a face triangle is listed twice";
    }
  }
  for (const auto& [key, cells] : faces) {
    const auto it = listed.find(key);
    if (cells.size() > 2) {
      std::string regions;
      for (const auto& c : cells) regions += absl::StrFormat(" %d", c.second);
      return absl::StrFormat("a face is shared by %d tetrahedra (regions%s, %s)", cells.size(),
                             regions, it == listed.end() ? "not listed" : "listed");
    }
    if (cells.size() == 2) {
      if (cells[0].first != Canonical3({cells[1].first[0], cells[1].first[2], cells[1].first[1]})) {
        return "two tetrahedra share a face with the same orientation";
      }
      if (it == listed.end()) {
        if (cells[0].second != cells[1].second) return "an unlisted face between two regions";
        continue;
      }
    } else if (it == listed.end()) {
      return "a face of one tetrahedron only is not a listed face: the mesh is not conforming";
    }
    // A listed face: the triangle's normal points from labels[0] into labels[1].
    const LabelPair l = it->second.second;
    for (const auto& [cycle, region] : cells) {
      const bool outward = cycle == it->second.first;  // same orientation as the triangle
      if (region != (outward ? l[0] : l[1])) {
        return absl::StrFormat("a tetrahedron of region %d on the wrong side of face (%d, %d)",
                               region, l[0], l[1]);
      }
    }
    const bool meshed0 = !excluded.Contains(l[0]);
    const bool meshed1 = l[1] != kOutsideLabel && !excluded.Contains(l[1]);
    if (static_cast<int>(cells.size()) != meshed0 + meshed1) {
      return absl::StrFormat("face (%d, %d) bounds %d tetrahedra", l[0], l[1], cells.size());
    }
  }
  for (const auto& [key, value] : listed) {
    if (!faces.contains(key)) return "a listed face bounds no tetrahedron";
  }
  return "";
}

int32_t Find(std::vector<int32_t>& parent, int32_t x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

// Per region: the tetrahedra's face-connected components against the surface's: every
// edge-connected component of the region's surface bounds tetrahedra of one component, and
// there are as many tetrahedron components as surface components enclosing positive volume
// (outer boundaries; the others bound cavities). "" when all hold.
std::string CheckComponents(const VolumeMesh& m, const InterfaceMesh& s, const LabelSet& excluded) {
  // Tetrahedron components, all regions at once (joined only within a region).
  const int32_t n = static_cast<int32_t>(m.tets.size());
  std::vector<int32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  absl::flat_hash_map<std::array<int32_t, 3>, std::vector<int32_t>> on_face;
  for (int32_t t = 0; t < n; ++t) {
    for (const auto& f : OutwardFaces(m.tets[t])) {
      std::vector<int32_t>& tets = on_face[Sorted3(f[0], f[1], f[2])];
      if (!tets.empty() && m.tet_regions[tets[0]] == m.tet_regions[t]) {
        parent[Find(parent, t)] = Find(parent, tets[0]);
      }
      tets.push_back(t);
    }
  }
  // Surface vertices by position in the volume mesh's numbering.
  std::map<Vec3, int32_t> vertex_of;
  for (size_t v = 0; v < m.positions.size(); ++v)
    vertex_of[m.positions[v]] = static_cast<int32_t>(v);
  for (const RegionSurface& r : ExtractRegionSurfaces(s)) {
    if (excluded.Contains(r.label)) continue;
    const int32_t nt = static_cast<int32_t>(r.triangles.size());
    std::vector<int32_t> sp(nt);
    std::iota(sp.begin(), sp.end(), 0);
    std::map<std::pair<int32_t, int32_t>, int32_t> edge;
    for (int32_t t = 0; t < nt; ++t) {
      for (int e = 0; e < 3; ++e) {
        int32_t a = r.triangles[t][e], b = r.triangles[t][(e + 1) % 3];
        auto [it, inserted] = edge.emplace(std::make_pair(std::min(a, b), std::max(a, b)), t);
        if (!inserted) sp[Find(sp, t)] = Find(sp, it->second);
      }
    }
    std::map<int32_t, double> volume6;            // surface component -> 6 x enclosed volume
    std::map<int32_t, std::set<int32_t>> solids;  // surface component -> tetrahedron components
    std::set<int32_t> region_solids;
    for (int32_t t = 0; t < nt; ++t) {
      const Triangle& tri = r.triangles[t];
      const Vec3 &a = r.positions[tri[0]], &b = r.positions[tri[1]], &c = r.positions[tri[2]];
      volume6[Find(sp, t)] += testing::Tet6({0, 0, 0}, a, b, c);
      const auto key = Sorted3(vertex_of.at(a), vertex_of.at(b), vertex_of.at(c));
      const auto f = on_face.find(key);
      if (f == on_face.end())
        return absl::StrFormat("region %d: a surface triangle bounds nothing", r.label);
      int32_t tet = -1;  // this region's tetrahedron on the face
      for (int32_t u : f->second) {
        if (m.tet_regions[u] == r.label) tet = u;
      }
      if (tet < 0)
        return absl::StrFormat("region %d: a surface triangle bounds none of its tetrahedra",
                               r.label);
      solids[Find(sp, t)].insert(Find(parent, tet));
      region_solids.insert(Find(parent, tet));
    }
    int outer = 0;
    for (const auto& [c, v] : volume6) {
      outer += v > 0;
      if (solids[c].size() != 1) {
        return absl::StrFormat("region %d: a surface component bounds %d tetrahedron components",
                               r.label, solids[c].size());
      }
    }
    std::set<int32_t> all_solids;
    for (int32_t t = 0; t < n; ++t) {
      if (m.tet_regions[t] == r.label) all_solids.insert(Find(parent, t));
    }
    if (all_solids != region_solids) {
      return absl::StrFormat("region %d: tetrahedra not reached from its surface", r.label);
    }
    if (static_cast<int>(all_solids.size()) != outer) {
      return absl::StrFormat("region %d: %d tetrahedron components, %d outer surface components",
                             r.label, all_solids.size(), outer);
    }
  }
  return "";
}

// `may_fail`: the surface may be one TetGen or the overlap check refuses; then the error must
// be InvalidArgument naming the region(s).
void CheckLevel(const Level& level, const FeMeshOptions& options, bool may_fail = false,
                bool check_threads = true) {
  SCOPED_TRACE(level.name);
  const LabelSet excluded(options.exclude);
  absl::StatusOr<VolumeMesh> mesh = TetrahedralizeInterfaceMesh(level.mesh, options);
  if (may_fail && !mesh.ok()) {
    EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument) << mesh.status();
    EXPECT_TRUE(absl::StartsWith(mesh.status().message(), "region")) << mesh.status();
    return;
  }
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_GT(mesh->tets.size(), 0u);
  EXPECT_EQ(CheckFeConformity(*mesh, excluded), "");
  EXPECT_EQ(testing::CheckAgreesWithSurface(*mesh, level.mesh, excluded, 1e-9), "");
  EXPECT_EQ(CheckComponents(*mesh, level.mesh, excluded), "");
  // No point added on the surface: the mesh's surface vertices are the level's.
  std::set<Vec3> surface_points(level.mesh.positions.begin(), level.mesh.positions.end());
  for (const Triangle& f : mesh->face_triangles) {
    for (int32_t v : f) EXPECT_TRUE(surface_points.contains(mesh->positions[v]));
  }
  if (!check_threads) return;
  // The same mesh from one thread.
  FeMeshOptions one = options;
  one.threads = 1;
  absl::StatusOr<VolumeMesh> again = TetrahedralizeInterfaceMesh(level.mesh, one);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->positions == mesh->positions);
  EXPECT_TRUE(again->tets == mesh->tets);
  EXPECT_TRUE(again->tet_regions == mesh->tet_regions);
}

// i.i.d. random labels: the extracted surface meshes; its simplified levels (10 %, 2 %) here
// have two regions whose meshes overlap (an interface triangle between regions 1 and 2 with a
// tetrahedron of each on one side, each region's own mesh filling its surface exactly: their
// surfaces cross), which must end in one error naming them, not in a mesh.
TEST(FeMesh, RandomMultiLabel) {
  const LabelVolume v = testing::RandomVolume({14, 13, 12}, {0, 1, 2, 3}, LabelType::kUint8, 3);
  const std::vector<Level> levels = Levels("iid random 14", v, {1.0, 0.1, 0.02});
  FeMeshOptions o;
  o.threads = 2;
  CheckLevel(levels[0], o);
  for (size_t i = 1; i < levels.size(); ++i) CheckLevel(levels[i], o, /*may_fail=*/true);
}

TEST(FeMesh, RandomNothingExcluded) {
  const LabelVolume v = testing::RandomVolume({12, 11, 10}, {0, 1, 2}, LabelType::kUint8, 7);
  for (const Level& l : Levels("iid random", v, {0.1})) {
    FeMeshOptions o;
    o.threads = 2;
    o.exclude = {};
    CheckLevel(l, o);
  }
}

TEST(FeMesh, MousePhantom) {
  // (At size 48 the 10 % and 2 % levels hold a flat pocket in region 7, a 4-triangle cavity of
  // 0.00085 mm^3, around which TetGen leaves no tetrahedron: an error naming the region; open.)
  const LabelVolume v = MousePhantom(64).value();
  const std::vector<Level> levels = Levels("mouse 64", v, {0.1, 0.02});
  FeMeshOptions o;
  o.threads = 2;
  for (const Level& l : levels) CheckLevel(l, o);
  // A largest edge makes more, smaller tetrahedra.
  FeMeshOptions fine = o;
  fine.max_edge_mm = 1.0;
  const VolumeMesh coarse = TetrahedralizeInterfaceMesh(levels[1].mesh, o).value();
  const VolumeMesh bounded = TetrahedralizeInterfaceMesh(levels[1].mesh, fine).value();
  EXPECT_GT(bounded.tets.size(), coarse.tets.size());
  // The sliver pass (flips and interior points, core/fe/sliver_flips.h) lifts the 1st
  // percentile of the tetrahedra's smallest dihedral angles (TetGen alone: about 6 degrees;
  // measured 9.7 at 2 %, 11.4 at 10 %).
  const double q[1] = {0.01};
  EXPECT_GE(TetMinDihedralQuantiles(coarse, q)[0], 9.0);
}

// A real volume made by others (../shared/data; skipped when absent): Cleaver2's mickey, 63^3,
// background label 1 (left out), a 27-voxel blob; every property at 10 % and 2 %.
TEST(FeMesh, SharedDataMickey) {
  const std::string path = std::string(MMT_SHARED_DATA) + "/cleaver2_mickey.nii.gz";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not present";
  const absl::StatusOr<LabelVolume> v = ReadLabelVolume(path);
  ASSERT_TRUE(v.ok()) << v.status();
  FeMeshOptions o;
  o.threads = 2;
  o.exclude = {1};
  for (const Level& l : Levels("mickey", *v, {0.1, 0.02})) CheckLevel(l, o);
}

// "" when every region's surface is a 2-manifold that does not intersect itself (CGAL), and no
// two triangles of the whole mesh without a common vertex meet (CGAL's exact predicates).
std::string CheckIntersectionFree(const InterfaceMesh& mesh) {
  const std::string regions = testing::CheckNoSelfIntersection(mesh);
  return regions.empty() ? testing::CheckNoCrossings(mesh) : regions;
}

// The feature edges (junction curves: not exactly two triangles of one label pair), sorted,
// each with the sorted label pairs of its triangles.
std::set<std::pair<std::array<int32_t, 2>, std::vector<LabelPair>>> FeatureEdges(
    const InterfaceMesh& m) {
  std::map<std::array<int32_t, 2>, std::vector<LabelPair>> edges;
  for (size_t t = 0; t < m.num_triangles(); ++t) {
    const Triangle& tri = m.triangles[t];
    for (int k = 0; k < 3; ++k) {
      edges[{std::min(tri[k], tri[(k + 1) % 3]), std::max(tri[k], tri[(k + 1) % 3])}].push_back(
          m.labels[t]);
    }
  }
  std::set<std::pair<std::array<int32_t, 2>, std::vector<LabelPair>>> out;
  for (auto& [e, pairs] : edges) {
    std::sort(pairs.begin(), pairs.end());
    if (pairs.size() != 2 || pairs[0] != pairs[1]) out.insert({e, pairs});
  }
  return out;
}

// Whether no vertex on the box (on a triangle with kOutsideLabel) moved and every vertex is
// within `bound` of where it was.
std::string CheckMoves(const InterfaceMesh& before, const InterfaceMesh& after, double bound) {
  if (after.positions.size() != before.positions.size()) return "vertex count changed";
  std::vector<char> box(before.num_vertices(), 0);
  for (size_t t = 0; t < before.triangles.size(); ++t) {
    if (before.labels[t][1] == kOutsideLabel) {
      for (int32_t v : before.triangles[t]) box[v] = 1;
    }
  }
  for (size_t v = 0; v < box.size(); ++v) {
    const double d = Norm(Sub(after.positions[v], before.positions[v]));
    if (box[v] && d != 0) return absl::StrFormat("box vertex %d moved", v);
    if (d > bound) return absl::StrFormat("vertex %d moved %g mm > %g", v, d, bound);
  }
  return "";
}

// The shaping of a level (edge flips inside patches, core/fe/surface_shaping.h, then wedge
// opening, core/fe/wedge_opening.h) keeps every surface guarantee: box vertices where they
// were, every vertex within the distance bound of where it was, every region closed,
// oriented, 2-manifold and intersection-free (CGAL, and over the whole mesh), no copy of a
// triangle, none degenerate, the junction curves' edges and their label pairs the same, the
// smallest triangle angle no smaller, every extracted vertex within the distance bound; and the
// shaped level meshes with every FE property. It flips something, leaves no meshed region's
// wedge below 10° (there were some) and is deterministic.
void CheckShaping(const std::string& name, const LabelVolume& volume, double fraction) {
  SCOPED_TRACE(name);
  MeshOptions mo;
  mo.threads = 2;
  ExecutionContext context;
  MeshResult r = MeshVolume(volume, mo, context).value();
  SimplifyOptions so;
  so.fractions = {fraction};
  std::vector<SimplifyLevel> levels =
      SimplifyInterfaceMesh(r.surface, r.mesh_geometry, so, context, 2).value();
  const InterfaceMesh before = levels[0].mesh;
  const double bound = 0.5 * std::min({r.mesh_geometry.spacing[0], r.mesh_geometry.spacing[1],
                                       r.mesh_geometry.spacing[2]});
  // The simplifier's distance bound is on nearby triangles (upper bounds); a few extracted
  // vertices may end further from the level, and none gets further through the shaping.
  // (Vertices only: no triangles to sample on.)
  const std::vector<Triangle> none;
  const double far = std::max(
      bound, SampledDistance(r.surface.positions, none, before.positions, before.triangles, 0));
  const int64_t flips =
      ShapeLevelsForFe(r.surface, r.mesh_geometry, -1.0, {0}, context, &levels).value();
  const InterfaceMesh& after = levels[0].mesh;
  EXPECT_GT(flips, 0);
  // Some wedges narrower than 10° before (29 on the 64 mouse, 18 on the random volume), none
  // after; fewer below the bound (20°; the moves' checks may leave some).
  const double wedge_bound = WedgeOpeningOptions().min_wedge_deg;
  EXPECT_FALSE(MeasureWedges(before, {0}, 10.0).empty());
  EXPECT_LT(MeasureWedges(after, {0}, wedge_bound).size(),
            MeasureWedges(before, {0}, wedge_bound).size());
  const std::vector<Wedge> narrow = MeasureWedges(after, {0}, 10.0);
  EXPECT_TRUE(narrow.empty()) << narrow.size() << " wedges below 10°, the first "
                              << narrow[0].angle_deg << "° of region " << narrow[0].region;
  EXPECT_EQ(CheckMoves(before, after, bound), "");
  EXPECT_TRUE(after.positions != before.positions);
  EXPECT_TRUE(after.grid == before.grid);
  EXPECT_TRUE(after.labels == before.labels);
  EXPECT_NE(after.triangles, before.triangles);
  EXPECT_EQ(testing::CheckRegionsClosed(after), "");
  EXPECT_EQ(testing::CheckNoDuplicateFaces(after), "");
  EXPECT_EQ(testing::CheckNoDegenerateTriangles(after), "");
  EXPECT_EQ(testing::CheckLabelOrder(after), "");
  EXPECT_EQ(CheckIntersectionFree(after), "");
  EXPECT_TRUE(FeatureEdges(after) == FeatureEdges(before));
  EXPECT_GE(ComputeTriangleShape(after).min_angle_deg, ComputeTriangleShape(before).min_angle_deg);
  EXPECT_LE(SampledDistance(r.surface.positions, none, after.positions, after.triangles, 0), far);
  // The same flips again, and with the candidate flips evaluated by 2 and 3 threads (batches
  // taken in queue order: the same flips in the same order).
  for (int threads : {1, 2, 3}) {
    std::vector<SimplifyLevel> again = {{fraction, 0, before, 0.0}};
    absl::StatusOr<int64_t> again_flips =
        ShapeLevelsForFe(r.surface, r.mesh_geometry, -1.0, {0}, context, &again, threads);
    ASSERT_TRUE(again_flips.ok());
    EXPECT_EQ(*again_flips, flips) << threads << " threads";
    EXPECT_TRUE(again[0].mesh.triangles == after.triangles) << threads << " threads";
    EXPECT_TRUE(again[0].mesh.positions == after.positions) << threads << " threads";
  }
  FeMeshOptions o;
  o.threads = 2;
  CheckLevel({name + ", shaped", after}, o, /*may_fail=*/false, /*check_threads=*/false);
}

TEST(FeMesh, ShapingKeepsTheSurfaceGuaranteesOnTheMouse) {
  CheckShaping("mouse 64 at 0.1", MousePhantom(64).value(), 0.1);
}

TEST(FeMesh, ShapingKeepsTheSurfaceGuaranteesOnRandomLabels) {
  CheckShaping("iid random 12 at 0.1",
               testing::RandomVolume({12, 12, 12}, {0, 1, 2, 3}, LabelType::kUint8, 1), 0.1);
}

// A region's wedges at an edge: the triangles sorted around it, the region between two
// neighbours the one their label sides name. A fold (two triangles of one label pair, 3° apart)
// and a junction-curve edge (three label pairs, sectors of 4°, 176° and 180°).
TEST(FeMesh, WedgesAroundAnEdge) {
  const double pi = std::numbers::pi, fold = 3.0 * pi / 180;
  InterfaceMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, std::cos(fold), std::sin(fold)}};
  m.grid.resize(4, GridPoint{0, 0, 0});
  // (0, 1, 2): normal +z, into region 2; (1, 0, 3) turned 3° from it about +x, into region 2.
  m.triangles = {{0, 1, 2}, {1, 0, 3}};
  m.labels = {{1, 2}, {1, 2}};
  std::vector<Wedge> w = MeasureWedges(m, {}, 10.0);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].region, 2);
  EXPECT_EQ(w[0].from, 0);
  EXPECT_EQ(w[0].to, 1);
  EXPECT_NEAR(w[0].angle_deg, 3.0, 1e-9);
  w = MeasureWedges(m, {}, 361.0);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[1].region, 1);
  EXPECT_NEAR(w[1].angle_deg, 357.0, 1e-9);
  EXPECT_TRUE(MeasureWedges(m, {2}, 10.0).empty());
  // Flipped labels: the narrow side is region 1's.
  m.labels = {{2, 1}, {2, 1}};
  w = MeasureWedges(m, {}, 10.0);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].region, 1);
  // A junction edge: apices at 0°, 4° and 180° about +x.
  const double four = 4.0 * pi / 180;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, std::cos(four), std::sin(four)},
                 {0.5, -1, 0}};
  m.grid.resize(5, GridPoint{0, 0, 0});
  m.triangles = {{1, 0, 2}, {0, 1, 3}, {0, 1, 4}};
  m.labels = {{1, 3}, {1, 2}, {2, 3}};
  w = MeasureWedges(m, {}, 361.0);
  ASSERT_EQ(w.size(), 3u);
  std::map<int32_t, double> by_region;
  for (const Wedge& x : w) by_region[x.region] = x.angle_deg;
  EXPECT_NEAR(by_region[1], 4.0, 1e-9);
  EXPECT_NEAR(by_region[2], 176.0, 1e-9);
  EXPECT_NEAR(by_region[3], 180.0, 1e-9);
  // Label sides that disagree around the edge: not measured.
  m.labels = {{1, 3}, {1, 2}, {1, 3}};
  EXPECT_TRUE(MeasureWedges(m, {}, 361.0).empty());
}

// A closed flat tetrahedron (region 1 inside, 0 outside and not meshed) has wedges near 0° at
// its rim; opening them must never move an apex through the opposite face, which turns the
// region inside out while both surfaces stay embedded. The three configurations were found by
// a random search that turned them over before the sweep's faces were checked; then random
// ones, each keeping a positive enclosed volume.
TEST(FeMesh, WedgeOpeningNeverTurnsARegionInsideOut) {
  const auto volume = [](const InterfaceMesh& m) {
    double s = 0;
    for (const Triangle& t : m.triangles) {
      s += Dot(m.positions[t[0]], Cross(m.positions[t[1]], m.positions[t[2]]));
    }
    return s / 6;
  };
  const auto open = [&](const std::array<Vec3, 4>& corners, double bound, const std::string& name) {
    InterfaceMesh m;
    m.positions.assign(corners.begin(), corners.end());
    m.grid.resize(4, GridPoint{0, 0, 0});
    m.triangles = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};
    m.labels.assign(4, {1, 0});  // normals towards label 0: region 1 inside
    if (volume(m) < 0) {
      for (Triangle& t : m.triangles) std::swap(t[1], t[2]);
    }
    WedgeOpeningOptions o;
    o.max_distance_mm = bound;
    const WedgeCounts c = OpenWedges(&m, nullptr, o);
    EXPECT_GT(volume(m), 0) << name << ", " << c.moves << " moves";
    return c.moves;
  };
  const std::array<Vec3, 4> found[3] = {
      {{{0.82932155696322407, 0.43971651543903728, 0.00085681736682062862},
        {0.72284249191033156, 0.16073773086377321, -0.017085108928643788},
        {-0.39154776253059637, -0.18677355898739598, 0.020366183317715548},
        {-0.57347230285011352, -0.3610652490511238, -0.0028811644456997348}}},
      {{{-0.31489015180833962, 0.70357325823795114, 0.014487221419276799},
        {0.19971560899447383, -0.093147678896037561, -0.01553418673666569},
        {-0.10538332025767733, 0.62043119868600194, -0.0083531478402622053},
        {0.28494754613543233, -0.21807206166396789, 0.02190847808942847}}},
      {{{-0.13945827257509572, -0.99518582444382231, -0.0017641534033987624},
        {-0.19934527577107167, 0.68509504666696308, -0.0015631359688052166},
        {0.019844422196236049, 0.35247254156723595, 0.0020743123957327604},
        {-0.19975884734096638, -0.81647184059950562, -0.0015892481228717734}}}};
  for (int i = 0; i < 3; ++i) open(found[i], 0.5, absl::StrFormat("found %d", i));
  uint64_t state = 7;
  const auto uniform = [&state] {  // in [-1, 1), splitmix64
    state += 0x9E3779B97F4A7C15ull;
    uint64_t z = state;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-52 - 1.0;
  };
  int64_t moved = 0;
  const int runs = testing::kSanitizedBuild ? 500 : 5000;
  for (int i = 0; i < runs; ++i) {
    const double sx = 1 + 9 * std::abs(uniform()), sy = 1 + 9 * std::abs(uniform());
    const double sz = 0.002 + 0.05 * std::abs(uniform());
    std::array<Vec3, 4> c;
    for (Vec3& p : c) p = {0.15 * sx * uniform(), 0.15 * sy * uniform(), sz * uniform()};
    moved += open(c, 0.5, absl::StrFormat("random %d", i)) > 0;
    if (HasFailure()) return;
  }
  EXPECT_GT(moved, runs / 2);  // the flat rims are opened: the test exercises moves
}

// TetGen's boundary recovery under -Y (its first interior Steiner point algorithm) leaves a
// Steiner point on a surface segment of region 1 of this shaped level (two of its triangles
// missing from the output); the retry with -Y/2 meshes it.
TEST(FeMesh, RandomLevelWhereTetGenLeavesASteinerPointOnTheSurface) {
  const LabelVolume v = RandomPhantom(16, 4, 5).value();
  ExecutionContext context;
  MeshOptions mo;
  mo.threads = 2;
  const MeshResult r = MeshVolume(v, mo, context).value();
  SimplifyOptions so;
  so.fractions = {0.1};
  std::vector<SimplifyLevel> levels =
      SimplifyInterfaceMesh(r.surface, r.mesh_geometry, so, context, 2).value();
  ASSERT_TRUE(ShapeLevelsForFe(r.surface, r.mesh_geometry, -1.0, {0}, context, &levels).ok());
  FeMeshOptions o;
  o.threads = 2;
  CheckLevel({"random phantom 16 seed 5 at 0.1, shaped", levels[0].mesh}, o);
}

// An infinite distance bound (`--max-distance inf`, the simplifier's "no bound") is no bound
// for the shaping either (no point grid of infinite cells, whose queries would make NaN cells).
TEST(FeMesh, ShapingWithoutADistanceBound) {
  const LabelVolume v = testing::RandomVolume({12, 12, 12}, {0, 1, 2, 3}, LabelType::kUint8, 1);
  ExecutionContext context;
  const MeshResult r = MeshVolume(v, MeshOptions(), context).value();
  SimplifyOptions so;
  so.fractions = {0.1};
  so.max_distance_mm = std::numeric_limits<double>::infinity();
  std::vector<SimplifyLevel> levels =
      SimplifyInterfaceMesh(r.surface, r.mesh_geometry, so, context, 2).value();
  const InterfaceMesh before = levels[0].mesh;
  EXPECT_GT(
      ShapeLevelsForFe(r.surface, r.mesh_geometry, so.max_distance_mm, {0}, context, &levels).value(),
      0);
  const InterfaceMesh& after = levels[0].mesh;
  EXPECT_EQ(CheckMoves(before, after, std::numeric_limits<double>::infinity()), "");
  EXPECT_EQ(testing::CheckRegionsClosed(after), "");
  EXPECT_EQ(CheckIntersectionFree(after), "");
  EXPECT_TRUE(FeatureEdges(after) == FeatureEdges(before));
  // The same with the candidate flips evaluated by 2 threads.
  std::vector<SimplifyLevel> again = {{0.1, 0, before, 0.0}};
  ASSERT_TRUE(
      ShapeLevelsForFe(r.surface, r.mesh_geometry, so.max_distance_mm, {0}, context, &again, 2)
          .ok());
  EXPECT_TRUE(again[0].mesh.triangles == after.triangles);
  EXPECT_TRUE(again[0].mesh.positions == after.positions);
  // A cancelled job stops before shaping a level.
  ExecutionContext cancelled;
  cancelled.Cancel();
  std::vector<SimplifyLevel> untouched = {{0.1, 0, before, 0.0}};
  EXPECT_EQ(
      ShapeLevelsForFe(r.surface, r.mesh_geometry, -1.0, {0}, cancelled, &untouched).status().code(),
      absl::StatusCode::kCancelled);
  EXPECT_TRUE(untouched[0].mesh.triangles == before.triangles);
}

// Two cubes of region 1 and 2 that overlap (a surface made by hand that intersects itself).
TEST(FeMesh, SelfIntersectingSurfaceIsOneClearError) {
  InterfaceMesh m;
  auto add_cube = [&](double shift, int32_t label) {
    const int32_t base = static_cast<int32_t>(m.positions.size());
    for (int i = 0; i < 8; ++i) {
      m.positions.push_back(
          {shift + (i & 1), static_cast<double>((i >> 1) & 1), static_cast<double>((i >> 2) & 1)});
      m.grid.push_back({0, 0, 0});
    }
    // Outward triangles of the unit cube.
    const int32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                 {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : quads) {
      m.triangles.push_back({base + q[0], base + q[1], base + q[2]});
      m.triangles.push_back({base + q[0], base + q[2], base + q[3]});
      m.labels.push_back({label, kOutsideLabel});
      m.labels.push_back({label, kOutsideLabel});
    }
  };
  add_cube(0.0, 1);
  // A good region on its own meshes.
  FeMeshOptions o;
  o.exclude = {};
  absl::StatusOr<VolumeMesh> ok = TetrahedralizeInterfaceMesh(m, o);
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_NEAR(testing::CellVolume(*ok), 1.0, 1e-12);
  // Region 1 made of two overlapping cubes.
  add_cube(0.5, 1);
  absl::StatusOr<VolumeMesh> bad = TetrahedralizeInterfaceMesh(m, o);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("region 1"), std::string::npos) << bad.status();
}

// A region's tetrahedra after the sliver pass fill what they filled before: every one positive,
// the same boundary faces (each on one tetrahedron, same orientation), every interior face on
// two, the same volume. Returns the smallest dihedral angle (degrees).
double CheckSliverPassKeepsTheRegion(const std::vector<Vec3>& before_points,
                                     const std::vector<Tetrahedron>& before,
                                     const std::vector<Vec3>& points,
                                     const std::vector<Tetrahedron>& after, int32_t fixed) {
  auto boundary = [](const std::vector<Tetrahedron>& tets) {
    std::map<std::array<int32_t, 3>, std::vector<std::array<int32_t, 3>>> faces;
    for (const Tetrahedron& t : tets) {
      for (const auto& f : OutwardFaces(t)) {
        std::array<int32_t, 3> k = f;
        std::sort(k.begin(), k.end());
        // Rotated so that its smallest corner comes first: the orientation kept.
        std::array<int32_t, 3> r = f;
        std::rotate(r.begin(), std::min_element(r.begin(), r.end()), r.end());
        faces[k].push_back(r);
      }
    }
    std::set<std::array<int32_t, 3>> out;
    for (const auto& [k, on] : faces) {
      EXPECT_LE(on.size(), 2u);
      if (on.size() == 1) out.insert(on[0]);
    }
    return out;
  };
  auto volume = [](const std::vector<Vec3>& p, const std::vector<Tetrahedron>& tets) {
    double v = 0;
    for (const Tetrahedron& t : tets) {
      const double d = Dot(Sub(p[t[1]], p[t[0]]),
                           Cross(Sub(p[t[2]], p[t[0]]), Sub(p[t[3]], p[t[0]])));
      EXPECT_GT(d, 0);
      v += d / 6;
    }
    return v;
  };
  for (int32_t v = 0; v < fixed; ++v) EXPECT_EQ(points[v], before_points[v]);
  EXPECT_EQ(boundary(after), boundary(before));
  const double v0 = volume(before_points, before);
  EXPECT_NEAR(volume(points, after), v0, 1e-12 * v0);
  double worst = 180;
  for (const Tetrahedron& t : after) {
    worst = std::min(worst, MinDihedralDeg(points[t[0]], points[t[1]], points[t[2]], points[t[3]]));
  }
  return worst;
}

// Edge removal: four tetrahedra around an interior edge uv (the worst 14.1 degrees), every
// point a surface point. No 2-3 flip and no interior point (the ring's candidates) lifts the
// worst above 21 degrees; the ring replaced by u and v joined to a fan of its link quadrilateral
// gives 28.1 degrees.
TEST(FeMesh, SliverPassRemovesAnInteriorEdge) {
  exactinit(0, 0, /*nofilter=*/1, 4, 4, 4);
  const std::vector<Vec3> points = {{0, 0, 1.43177312},   {0, 0, -0.92698069},
                                    {1.11, 0.252, 0.798}, {0.103, -0.497, 0.891},
                                    {-1.326, 0.368, -0.49}, {-0.151, 0.76, 0.504}};
  std::vector<Tetrahedron> tets;
  for (int32_t k = 0; k < 4; ++k) tets.push_back({0, 1, 2 + k, 2 + (k + 1) % 4});
  double worst = 180;
  for (const Tetrahedron& t : tets) {
    worst = std::min(worst, MinDihedralDeg(points[t[0]], points[t[1]], points[t[2]], points[t[3]]));
  }
  EXPECT_LT(worst, 14.1);
  std::vector<Vec3> p = points;
  std::vector<Tetrahedron> t = tets;
  const FlipCounts counts = ImproveByFlips(&p, &t, 6, 20.0, 4, 20.0);
  EXPECT_EQ(counts.edge_removals, 1);
  EXPECT_GT(CheckSliverPassKeepsTheRegion(points, tets, p, t, 6), 28.0);
}

// Edge removal on random rings of 4-7 positive tetrahedra around an edge, their links far from
// convex (ring points at random radii and heights): whatever the pass does, the ring's region
// is filled exactly as before (CheckSliverPassKeepsTheRegion), and edge removals happen.
TEST(FeMesh, SliverPassKeepsRandomRings) {
  exactinit(0, 0, /*nofilter=*/1, 4, 4, 4);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  int64_t rings = 0, removals = 0;
  for (int iter = 0; iter < 3000 && !HasFailure(); ++iter) {
    const int n = 4 + static_cast<int>(rng() % 4);
    std::vector<Vec3> points = {{0.1 * (u(rng) - 0.5), 0.1 * (u(rng) - 0.5), 0.3 + u(rng)},
                                {0.1 * (u(rng) - 0.5), 0.1 * (u(rng) - 0.5), -0.3 - u(rng)}};
    std::vector<double> turn(n);
    for (double& a : turn) a = 2 * std::numbers::pi * u(rng);
    std::sort(turn.begin(), turn.end());
    for (int k = 0; k < n; ++k) {
      const double r = 0.2 + 1.5 * u(rng);
      points.push_back({r * std::cos(-turn[k]), r * std::sin(-turn[k]), 1.4 * (u(rng) - 0.5)});
    }
    std::vector<Tetrahedron> tets;
    bool positive = true;
    for (int32_t k = 0; k < n; ++k) {
      const Tetrahedron t = {0, 1, 2 + k, 2 + (k + 1) % n};
      const Vec3* p = points.data();
      positive &= Dot(Sub(p[t[1]], p[t[0]]), Cross(Sub(p[t[2]], p[t[0]]), Sub(p[t[3]], p[t[0]]))) > 0;
      tets.push_back(t);
    }
    if (!positive) continue;
    ++rings;
    std::vector<Vec3> p = points;
    std::vector<Tetrahedron> t = tets;
    removals += ImproveByFlips(&p, &t, n + 2, 20.0, 4, 20.0).edge_removals;
    CheckSliverPassKeepsTheRegion(points, tets, p, t, n + 2);
  }
  EXPECT_GT(rings, 300);
  EXPECT_GT(removals, 100) << rings << " rings";
}

// The grown-cavity sweeps move a point whose cavity meets a boundary face it does not see to
// that face's inner side (at most 6 times) before giving it up. On i.i.d. random labels, 12^3,
// seed 4, at 10 % (10.4 k tetrahedra): 21 tetrahedra below 5 degrees without the moves, 19
// with them.
TEST(FeMesh, SliverPassMovesBlockedPointsInside) {
  const LabelVolume v = testing::RandomVolume({12, 12, 12}, {0, 1, 2, 3}, LabelType::kUint8, 4);
  const std::vector<Level> levels = Levels("iid random 12, seed 4", v, {0.1});
  FeMeshOptions o;
  o.threads = 2;
  const absl::StatusOr<VolumeMesh> m = TetrahedralizeInterfaceMesh(levels[0].mesh, o);
  ASSERT_TRUE(m.ok()) << m.status();
  int below = 0;
  for (const Tetrahedron& t : m->tets) {
    const Vec3* p = m->positions.data();
    below += MinDihedralDeg(p[t[0]], p[t[1]], p[t[2]], p[t[3]]) < 5.0;
  }
  EXPECT_LE(below, 19);
  CheckLevel(levels[0], o);
}

// Thin places (core/fe/wedge_opening.h, OpenThinGaps, after the flips and the wedge opening):
// on the 64 mouse at 10 % some vertices are nearer than a quarter of their triangles' mean edge
// to a triangle of one of their regions not on them; the moves leave fewer, keep one bound for
// both openings, the connectivity, closed regions, no intersections and the shapes, and the
// level meshes with every FE property. (The extracted vertices' distance to the level and the
// same result at 1, 2 and 3 threads are CheckShaping's, whose ShapeLevelsForFe runs this step.)
TEST(FeMesh, ThinGapOpeningWidensThinPlaces) {
  MeshOptions mo;
  mo.threads = 2;
  ExecutionContext context;
  MeshResult r = MeshVolume(MousePhantom(64).value(), mo, context).value();
  SimplifyOptions so;
  so.fractions = {0.1};
  std::vector<SimplifyLevel> levels =
      SimplifyInterfaceMesh(r.surface, r.mesh_geometry, so, context, 2).value();
  InterfaceMesh& level = levels[0].mesh;
  const double bound = 0.5 * std::min({r.mesh_geometry.spacing[0], r.mesh_geometry.spacing[1],
                                       r.mesh_geometry.spacing[2]});
  ShapeSurfaceForFe(&level, &r.surface, {.max_distance_mm = bound});
  const InterfaceMesh flipped = level;
  WedgeOpeningOptions w;
  w.max_distance_mm = bound;
  InterfaceMesh before = level;
  OpenWedges(&before, &r.surface, w);
  const auto [wedges, gaps] = OpenWedgesAndThinGaps(&level, &r.surface, w);
  EXPECT_GT(wedges.moves, 0);
  EXPECT_GT(gaps.thin_before, 0);
  EXPECT_GT(gaps.moves, 0);
  EXPECT_LT(gaps.thin_after, gaps.thin_before);
  EXPECT_TRUE(level.positions != before.positions);
  // One bound for both steps.
  EXPECT_EQ(CheckMoves(flipped, level, bound), "");
  EXPECT_TRUE(level.triangles == before.triangles);
  EXPECT_TRUE(level.labels == before.labels);
  EXPECT_EQ(testing::CheckRegionsClosed(level), "");
  EXPECT_EQ(testing::CheckNoDegenerateTriangles(level), "");
  EXPECT_EQ(CheckIntersectionFree(level), "");
  EXPECT_GE(ComputeTriangleShape(level).min_angle_deg,
            std::min(5.0, ComputeTriangleShape(before).min_angle_deg));
  // No more meshed wedges below 20° than before (measured: each move's sorted sectors do not
  // fall lexicographically, which alone would allow a second one to fall below the bound).
  EXPECT_LE(MeasureWedges(level, {0}, 20.0).size(), MeasureWedges(before, {0}, 20.0).size());
  FeMeshOptions o;
  o.threads = 2;
  CheckLevel({"mouse 64 at 0.1, thin places opened", level}, o, false, false);
}

}  // namespace
}  // namespace mmt
