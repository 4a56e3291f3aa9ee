// The phantoms and the real volumes in ../shared/data (skipped when absent): every property of
// an interface mesh, and region volumes that match voxel volumes.
#include <cmath>
#include <filesystem>
#include <set>

#include "core/execution_context.h"
#include "core/grid/phantom.h"
#include "core/io/image_io.h"
#include "core/measure/mesh_statistics.h"
#include "core/mesh_pipeline.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

MeshResult Mesh(const LabelVolume& v) {
  ExecutionContext context;
  absl::StatusOr<MeshResult> r = MeshVolume(v, MeshOptions{}, context);
  EXPECT_TRUE(r.ok()) << r.status();
  return std::move(r).value();
}

double Volume(const SurfaceStatistics& s, int32_t label) {
  for (const RegionStatistics& r : s.regions) {
    if (r.label == label) return r.volume_mm3;
  }
  return 0.0;
}

void ExpectClosedAndFilling(const MeshResult& r, const std::string& what) {
  const SurfaceStatistics s = ComputeSurfaceStatistics(r.surface);
  double total = 0.0;
  for (const RegionStatistics& region : s.regions) {
    EXPECT_EQ(region.open_edges + region.nonmanifold_edges + region.nonmanifold_vertices +
                  region.inconsistent_edges,
              0)
        << what << " region " << region.label;
    total += region.volume_mm3;
  }
  const VolumeGeometry& g = r.mesh_geometry;
  const double box = (g.dims[0] - 1) * (g.dims[1] - 1) * (g.dims[2] - 1) * g.VoxelVolume();
  EXPECT_NEAR(total, box, 1e-9 * box) << what;
}

TEST(MousePhantom, AnatomyIsMeshedSeamlessly) {
  const LabelVolume v = MousePhantom(128).value();
  EXPECT_EQ(v.geometry().dims, (std::array<int64_t, 3>{128, 96, 128}));
  EXPECT_NE(v.geometry().spacing[0], v.geometry().spacing[2]);  // anisotropic
  const MeshResult r = Mesh(v);
  EXPECT_EQ(testing::CheckInterfaceMesh(v, r.surface), "");
  ExpectClosedAndFilling(r, "mouse");
  std::set<std::pair<int32_t, int32_t>> pairs;
  for (const LabelPair& l : r.surface.labels) pairs.insert({l[0], l[1]});
  EXPECT_TRUE(pairs.count({kMouseLeftLung, kMouseHeart})) << "heart must touch the left lung";
  EXPECT_TRUE(pairs.count({kMouseRightLung, kMouseHeart})) << "heart must touch the right lung";
  EXPECT_TRUE(pairs.count({kMouseAir, kMouseSkin}));
  EXPECT_FALSE(pairs.count({kMouseAir, kMouseSoftTissue})) << "skin must wrap the trunk";
  const LabelCounts counts = CountLabels(v.bytes().data(), v.type(), v.geometry().voxel_count());
  EXPECT_EQ(counts.size(), 9u);
  // The smooth organs: enclosed volume within 2 % of their voxel volume.
  const SurfaceStatistics s = ComputeSurfaceStatistics(r.surface);
  for (int32_t organ : {kMouseLeftLung, kMouseRightLung, kMouseHeart, kMouseLiver, kMouseKidney}) {
    const double voxels = counts[organ].second * v.geometry().VoxelVolume();
    EXPECT_NEAR(Volume(s, organ), voxels, 0.02 * voxels) << MouseLabelName(organ);
  }
}

TEST(SpheresPhantom, ShellVolumesMatchTheirVoxels) {
  const LabelVolume v = SpheresPhantom(64, 4).value();
  const MeshResult r = Mesh(v);
  EXPECT_EQ(testing::CheckInterfaceMesh(v, r.surface), "");
  ExpectClosedAndFilling(r, "spheres");
  const SurfaceStatistics s = ComputeSurfaceStatistics(r.surface);
  for (const auto& [label, count] : CountLabels(v.bytes().data(), v.type(), v.geometry().voxel_count())) {
    if (label == 0) continue;  // the background touches the box
    EXPECT_NEAR(Volume(s, label), static_cast<double>(count), 0.02 * count) << label;
  }
}

TEST(RandomPhantom, EveryConfigurationStaysSeamless) {
  const LabelVolume v = RandomPhantom(24, 8, 5).value();
  const MeshResult r = Mesh(v);
  EXPECT_EQ(testing::CheckInterfaceMesh(v, r.surface), "");
  ExpectClosedAndFilling(r, "random");
  EXPECT_FALSE(RandomPhantom(8, 70000, 1).ok());
  EXPECT_EQ(RandomPhantom(8, 300, 1)->type(), LabelType::kUint16);
}

class SharedData : public ::testing::TestWithParam<const char*> {};

TEST_P(SharedData, RealVolumeIsMeshedSeamlessly) {
  const std::string path = std::string(MMT_SHARED_DATA) + "/" + GetParam();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not present";
  const absl::StatusOr<LabelVolume> v = ReadLabelVolume(path);
  ASSERT_TRUE(v.ok()) << v.status();
  const MeshResult r = Mesh(*v);
  EXPECT_EQ(testing::CheckInterfaceMesh(*v, r.surface), "") << path;
  ExpectClosedAndFilling(r, path);
}

INSTANTIATE_TEST_SUITE_P(Volumes, SharedData,
                         ::testing::Values("cleaver2_mickey.nrrd", "cleaver2_mickey.nii.gz",
                                           "mcxlab_skinvessel.nii.gz", "mcxlab_colin27.nii.gz"));

}  // namespace
}  // namespace mmt
