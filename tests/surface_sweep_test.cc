// The whole-volume sweep: closed, crack-free, seamless interface meshes on random and smooth
// volumes, for every label type, with the same bytes whatever the thread count.
#include <cmath>
#include <cstring>
#include <random>

#include "core/execution_context.h"
#include "core/measure/mesh_statistics.h"
#include "core/mesh_pipeline.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

using testing::CheckInterfaceMesh;
using testing::RandomVolume;

MeshResult Mesh(const LabelVolume& v, int threads = 1) {
  MeshOptions options;
  options.threads = threads;
  ExecutionContext context;
  absl::StatusOr<MeshResult> r = MeshVolume(v, options, context);
  EXPECT_TRUE(r.ok()) << r.status();
  return std::move(r).value();
}

double BoxVolume(const VolumeGeometry& g) {
  return (g.dims[0] - 1) * (g.dims[1] - 1) * (g.dims[2] - 1) * g.VoxelVolume();
}

void CheckStatistics(const MeshResult& r, const std::string& what) {
  const SurfaceStatistics s = ComputeSurfaceStatistics(r.surface);
  double total = 0.0;
  for (const RegionStatistics& rs : s.regions) {
    EXPECT_EQ(rs.open_edges, 0) << what << " region " << rs.label;
    EXPECT_EQ(rs.inconsistent_edges, 0) << what << " region " << rs.label;
    // Each region is a regular neighbourhood of its nodes in the tetrahedral grid, so its
    // surface is a closed 2-manifold.
    EXPECT_EQ(rs.nonmanifold_edges, 0) << what << " region " << rs.label;
    EXPECT_EQ(rs.nonmanifold_vertices, 0) << what << " region " << rs.label;
    EXPECT_GT(rs.volume_mm3, 0.0) << what << " region " << rs.label;
    total += rs.volume_mm3;
  }
  const double box = BoxVolume(r.mesh_geometry);
  EXPECT_NEAR(total, box, 1e-9 * box) << what;
}

struct RandomCase {
  int labels;
  LabelType type;
  int32_t first_label, step;
};

class RandomVolumes : public ::testing::TestWithParam<RandomCase> {};

TEST_P(RandomVolumes, InterfaceMeshIsClosedSeamlessAndFillsTheBox) {
  const RandomCase c = GetParam();
  std::vector<int32_t> labels;
  for (int n = 0; n < c.labels; ++n) labels.push_back(static_cast<int32_t>(int64_t{c.first_label} + int64_t{n} * c.step));
  for (uint64_t seed : {1, 2}) {
    const LabelVolume v = RandomVolume({13 + static_cast<int64_t>(seed), 11, 9}, labels, c.type, seed);
    const MeshResult r = Mesh(v);
    const std::string what = "labels " + std::to_string(c.labels) + " seed " + std::to_string(seed);
    ASSERT_GT(r.surface.num_triangles(), 0u);
    EXPECT_EQ(CheckInterfaceMesh(v, r.surface), "") << what;
    CheckStatistics(r, what);
  }
}

INSTANTIATE_TEST_SUITE_P(
    LabelCounts, RandomVolumes,
    ::testing::Values(RandomCase{2, LabelType::kUint8, 0, 1}, RandomCase{3, LabelType::kUint8, 0, 1},
                      RandomCase{4, LabelType::kUint8, 0, 1}, RandomCase{8, LabelType::kUint8, 0, 1},
                      RandomCase{8, LabelType::kUint16, 65535 - 7 * 9000, 9000},
                      RandomCase{5, LabelType::kInt16, -300, 150},
                      RandomCase{6, LabelType::kInt32, -2000000000, 800000000}));

TEST(SurfaceSweep, AnisotropicFlippedAndRotatedGeometry) {
  LabelVolume v = RandomVolume({10, 9, 8}, {0, 1, 2, 3}, LabelType::kUint8, 5);
  VolumeGeometry g = v.geometry();
  g.spacing = {0.5, 0.25, 1.5};
  g.origin = {-3, 7, 2};
  // A rotation about z by 30 degrees composed with a reflection of x: determinant -1.
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  g.direction = {-c, -s, 0, -s, c, 0, 0, 0, 1};
  LabelVolume w = LabelVolume::Create(g, v.type()).value();
  std::memcpy(w.mutable_bytes().data(), v.bytes().data(), v.bytes().size());
  const MeshResult r = Mesh(w);
  EXPECT_EQ(CheckInterfaceMesh(w, r.surface), "");
  CheckStatistics(r, "flipped");
}

TEST(SurfaceSweep, SmoothRegionVolumesMatchTheirVoxelVolumes) {
  // Nested spheres with radii 16 and 9 voxels (anisotropic voxels), centred in the box.
  VolumeGeometry g;
  g.dims = {48, 48, 32};
  g.spacing = {0.5, 0.5, 0.75};
  const LabelVolume v = testing::MakeVolume(g, LabelType::kUint8, [](int64_t i, int64_t j, int64_t k) {
    const double x = (i - 23.5) * 0.5, y = (j - 23.5) * 0.5, z = (k - 15.5) * 0.75;
    const double r = std::sqrt(x * x + y * y + z * z);
    return r < 4.5 ? 2 : r < 8.0 ? 1 : 0;
  });
  const MeshResult r = Mesh(v, 2);
  EXPECT_EQ(CheckInterfaceMesh(v, r.surface), "");
  const SurfaceStatistics s = ComputeSurfaceStatistics(r.surface);
  for (const auto& [label, count] : CountLabels(v.bytes().data(), v.type(), v.geometry().voxel_count())) {
    if (label == 0) continue;  // touches the box: loses half a voxel layer by construction
    const double voxels = count * g.VoxelVolume();
    double inside = 0.0;  // its surface includes the inner boundaries, so nested regions are not counted
    for (const RegionStatistics& rs : s.regions) {
      if (rs.label == label) inside = rs.volume_mm3;
    }
    EXPECT_NEAR(inside, voxels, 0.02 * voxels) << "label " << label;
  }
}

TEST(SurfaceSweep, OutputIsIdenticalForAnyThreadCount) {
  const LabelVolume v = RandomVolume({40, 30, 37}, {0, 1, 2, 3, 4}, LabelType::kUint8, 9);
  const MeshResult one = Mesh(v, 1);
  for (int threads : {2, 7}) {
    const MeshResult many = Mesh(v, threads);
    ASSERT_EQ(one.surface.num_vertices(), many.surface.num_vertices());
    ASSERT_EQ(one.surface.num_triangles(), many.surface.num_triangles());
    EXPECT_EQ(std::memcmp(one.surface.positions.data(), many.surface.positions.data(),
                          one.surface.positions.size() * sizeof(Vec3)), 0);
    EXPECT_EQ(std::memcmp(one.surface.triangles.data(), many.surface.triangles.data(),
                          one.surface.triangles.size() * sizeof(Triangle)), 0);
    EXPECT_EQ(std::memcmp(one.surface.labels.data(), many.surface.labels.data(),
                          one.surface.labels.size() * sizeof(LabelPair)), 0);
  }
}

TEST(SurfaceSweep, ReservedOutsideLabelIsRefused) {
  const LabelVolume v = RandomVolume({6, 6, 6}, {0, -1, 3}, LabelType::kInt16, 3);
  ExecutionContext context;
  const absl::StatusOr<MeshResult> r = MeshVolume(v, MeshOptions{}, context);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("reserved"), absl::string_view::npos) << r.status();
}

TEST(SurfaceSweep, CancelledContextStopsTheSweep) {
  const LabelVolume v = RandomVolume({20, 20, 20}, {0, 1}, LabelType::kUint8, 3);
  ExecutionContext context;
  context.Cancel();
  const absl::StatusOr<MeshResult> r = MeshVolume(v, MeshOptions{}, context);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
}

TEST(SurfaceSweep, HomogeneousVolumeIsJustTheBox) {
  VolumeGeometry g;
  g.dims = {5, 4, 3};
  const LabelVolume v = testing::MakeVolume(g, LabelType::kUint8, [](auto...) { return 7; });
  const MeshResult r = Mesh(v);
  EXPECT_EQ(CheckInterfaceMesh(v, r.surface), "");
  // Two triangles per boundary square.
  EXPECT_EQ(r.surface.num_triangles(), 2u * 2 * (4 * 3 + 4 * 2 + 3 * 2));
  CheckStatistics(r, "homogeneous");
}

}  // namespace
}  // namespace mmt
