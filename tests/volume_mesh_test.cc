// The volume mesh: positive, conforming cells in every configuration, faces equal to the
// interface mesh's triangles, region volumes equal to the enclosed volumes, same bytes for any
// thread count and for the streaming sweep.
#include <cstring>

#include "absl/strings/str_cat.h"
#include "core/execution_context.h"
#include "core/grid/grid_transform.h"
#include "core/grid/phantom.h"
#include "core/mesh_pipeline.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"
#include "tests/volume_support.h"

namespace mmt {
namespace {

MeshResult Mesh(const LabelVolume& v, bool pure, std::vector<int32_t> exclude, int threads = 1) {
  MeshOptions o;
  o.volume = true;
  o.pure_tets = pure;
  o.exclude = std::move(exclude);
  o.threads = threads;
  ExecutionContext context;
  absl::StatusOr<MeshResult> r = MeshVolume(v, o, context);
  EXPECT_TRUE(r.ok()) << r.status();
  return std::move(r).value();
}

double BoxVolume(const VolumeGeometry& g) {
  return (g.dims[0] - 1) * (g.dims[1] - 1) * (g.dims[2] - 1) * g.VoxelVolume();
}

void CheckAll(const LabelVolume& v, bool pure, const std::vector<int32_t>& exclude,
              const std::string& what) {
  const MeshResult r = Mesh(v, pure, exclude);
  const LabelSet excluded(exclude);
  ASSERT_GT(r.volume.num_cells(), 0u) << what;
  EXPECT_EQ(testing::CheckConformity(r.volume, r.mesh_geometry, excluded), "") << what;
  EXPECT_EQ(testing::CheckAgreesWithSurface(r.volume, r.surface, excluded, 1e-9), "") << what;
  if (pure) {
    EXPECT_TRUE(r.volume.pyramids.empty() && r.volume.prisms.empty()) << what;
    EXPECT_TRUE(r.volume.face_quads.empty()) << what;
  }
  if (exclude.empty()) {
    const double box = BoxVolume(r.mesh_geometry);
    EXPECT_NEAR(testing::CellVolume(r.volume), box, 1e-9 * box) << what;
  }
}

struct Case {
  int labels;
  bool pure;
  std::vector<int32_t> exclude;
};

class RandomVolumes : public ::testing::TestWithParam<Case> {};

TEST_P(RandomVolumes, CellsArePositiveConformingAndMatchTheSurface) {
  const Case c = GetParam();
  std::vector<int32_t> labels;
  for (int n = 0; n < c.labels; ++n) labels.push_back(n);
  for (uint64_t seed : {1, 2}) {
    const LabelVolume v = testing::RandomVolume({11 + static_cast<int64_t>(seed), 9, 8}, labels,
                                                LabelType::kUint8, seed);
    CheckAll(v, c.pure, c.exclude,
             absl::StrCat(c.labels, " labels, ", c.pure ? "pure" : "mixed", ", seed ", seed));
  }
}

INSTANTIATE_TEST_SUITE_P(
    LabelsModesExclusions, RandomVolumes,
    ::testing::Values(Case{2, false, {}}, Case{2, true, {}}, Case{3, false, {}}, Case{3, true, {}},
                      Case{4, false, {}}, Case{4, true, {}}, Case{8, false, {}}, Case{8, true, {}},
                      Case{4, false, {0}}, Case{4, true, {0}}, Case{8, false, {0, 3, 5}},
                      Case{8, true, {1, 2}}));

TEST(VolumeMesh, MousePhantomMixedAndPure) {
  const LabelVolume v = MousePhantom(48).value();
  for (bool pure : {false, true}) {
    CheckAll(v, pure, {kMouseAir}, pure ? "mouse pure" : "mouse mixed");
    CheckAll(v, pure, {}, pure ? "mouse pure, all labels" : "mouse mixed, all labels");
  }
}

TEST(VolumeMesh, SpheresPhantomAndFlippedDirection) {
  const LabelVolume s = SpheresPhantom(20, 4).value();
  CheckAll(s, false, {0}, "spheres");
  LabelVolume v = testing::RandomVolume({9, 8, 7}, {0, 1, 2}, LabelType::kInt16, 4);
  VolumeGeometry g = v.geometry();
  g.direction = {-1, 0, 0, 0, 1, 0, 0, 0, 1};  // a reflection
  g.spacing = {0.5, 1.0, 2.0};
  LabelVolume w = LabelVolume::Create(g, v.type()).value();
  std::memcpy(w.mutable_bytes().data(), v.bytes().data(), v.bytes().size());
  CheckAll(w, false, {}, "reflected mixed");
  CheckAll(w, true, {2}, "reflected pure");
}

TEST(VolumeMesh, AllExcludedGivesNoCells) {
  const LabelVolume v = testing::RandomVolume({6, 6, 6}, {4, 5}, LabelType::kUint8, 1);
  const MeshResult r = Mesh(v, false, {4, 5});
  EXPECT_EQ(r.volume.num_cells(), 0u);
  EXPECT_EQ(r.volume.num_vertices(), 0u);
  EXPECT_GT(r.surface.num_triangles(), 0u);  // the surface keeps every interface
}

void ExpectSameVolume(const VolumeMesh& a, const VolumeMesh& b, const std::string& what) {
  auto same = [&](const auto& x, const auto& y, const char* name) {
    ASSERT_EQ(x.size(), y.size()) << what << " " << name;
    if (!x.empty()) {
      EXPECT_EQ(std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])), 0) << what << " " << name;
    }
  };
  same(a.positions, b.positions, "positions");
  same(a.tets, b.tets, "tets");
  same(a.tet_regions, b.tet_regions, "tet regions");
  same(a.pyramids, b.pyramids, "pyramids");
  same(a.prisms, b.prisms, "prisms");
  same(a.prism_regions, b.prism_regions, "prism regions");
  same(a.face_triangles, b.face_triangles, "face triangles");
  same(a.face_triangle_labels, b.face_triangle_labels, "face labels");
  same(a.face_quads, b.face_quads, "face quads");
}

TEST(VolumeMesh, IdenticalForAnyThreadCountAndWhenStreamed) {
  const LabelVolume v = testing::RandomVolume({21, 17, 19}, {0, 1, 2, 3, 4}, LabelType::kUint8, 8);
  for (bool pure : {false, true}) {
    const MeshResult one = Mesh(v, pure, {0}, 1);
    for (int threads : {2, 7}) ExpectSameVolume(one.volume, Mesh(v, pure, {0}, threads).volume, "threads");
    MeshBuilder sink{GridTransform(v.geometry())};
    MeshOptions o;
    o.volume = true;
    o.pure_tets = pure;
    o.threads = 3;
    ExecutionContext context;
    auto p = MeshPipeline::Create(v.geometry(), v.type(), o, &sink, &context).value();
    for (int64_t k = 0; k < v.geometry().dims[2]; ++k) {
      ASSERT_TRUE(p->AddSlice(SliceRef{v.slice(k), nullptr}).ok());
    }
    ASSERT_TRUE(p->Finish().ok());
    ExpectSameVolume(one.volume, sink.volume(), "streamed");
  }
}

TEST(VolumeMesh, DownsampledVolumeStaysConforming) {
  const LabelVolume v = MousePhantom(64).value();
  MeshOptions o;
  o.volume = true;
  o.downsample = 2;
  ExecutionContext context;
  const MeshResult r = MeshVolume(v, o, context).value();
  EXPECT_EQ(r.mesh_geometry.dims[0], 32);
  EXPECT_EQ(testing::CheckConformity(r.volume, r.mesh_geometry, LabelSet({0})), "");
}

}  // namespace
}  // namespace mmt
