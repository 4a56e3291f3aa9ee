#include "core/packed_ints.h"

#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "core/execution_context.h"
#include "core/grid/phantom.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "core/refine/surface_smoothing.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

std::vector<int32_t> RoundTrip(const std::vector<int32_t>& v) {
  const PackedInts packed(v.data(), v.size());
  EXPECT_EQ(packed.size(), v.size());
  std::vector<int32_t> out(v.size() + 1, 12345);  // one guard past the end
  packed.Unpack(out.data());
  EXPECT_EQ(out.back(), 12345) << "wrote past the end";
  out.pop_back();
  return out;
}

TEST(PackedIntsTest, EmptyAndSingle) {
  EXPECT_TRUE(RoundTrip({}).empty());
  EXPECT_EQ(RoundTrip({0}), std::vector<int32_t>{0});
  EXPECT_EQ(RoundTrip({-7}), std::vector<int32_t>{-7});
}

TEST(PackedIntsTest, ExtremesAndWrappingDifferences) {
  constexpr int32_t lo = std::numeric_limits<int32_t>::min();
  constexpr int32_t hi = std::numeric_limits<int32_t>::max();
  const std::vector<int32_t> v = {lo, hi, lo, lo, 0, hi, hi, hi, -1, 0, lo, -1, 1};
  EXPECT_EQ(RoundTrip(v), v);
}

TEST(PackedIntsTest, RandomRunsAndSteps) {
  std::mt19937 rng(15);
  std::vector<int32_t> v;
  for (int run = 0; run < 20000; ++run) {
    const int kind = static_cast<int>(rng() % 4);
    const int length = 1 + static_cast<int>(rng() % 40);
    const int32_t value = static_cast<int32_t>(rng());
    for (int i = 0; i < length; ++i) {
      if (kind == 0) {
        v.push_back(value);  // a run
      } else if (kind == 1) {
        v.push_back(static_cast<int32_t>(rng()));  // noise
      } else {
        v.push_back(static_cast<int32_t>(rng() % 1000) - 500);  // small values
      }
    }
  }
  EXPECT_EQ(RoundTrip(v), v);
}

TEST(PackedIntsTest, RunsAndNearbyIdsArePackedSmall) {
  // Region labels in long runs: a few bytes per run.
  std::vector<int32_t> regions;
  for (int r = 0; r < 1000; ++r) regions.insert(regions.end(), 100, r % 7);
  const PackedInts packed_regions(regions.data(), regions.size());
  EXPECT_LT(packed_regions.bytes(), 3 * 1000u);
  // Triangles of nearby vertex ids: under 2 bytes per id, against 4.
  std::vector<int32_t> ids;
  for (int32_t t = 0; t < 30000; ++t) {
    ids.push_back(t);
    ids.push_back(t + 5);
    ids.push_back(t + 40);
  }
  const PackedInts packed_ids(ids.data(), ids.size());
  EXPECT_LT(packed_ids.bytes(), 2 * ids.size());
  EXPECT_EQ(RoundTrip(ids), ids);
}

// A refined job packs the volume's regions and faces while smoothing runs: they come back
// bit for bit, and the positions are those of smoothing the unpacked meshes.
TEST(PackedIntsTest, RefineMeshesPutsTheVolumeExtrasBack) {
  for (bool pure : {false, true}) {
    MeshJobOptions job;
    job.mesh.volume = true;
    job.mesh.pure_tets = pure;
    job.mesh.threads = 2;
    job.smoothing.iterations = 2;
    ExecutionContext context;
    MeshResult r = MeshVolume(MousePhantom(32).value(), job.mesh, context).value();
    const MeshResult before = r;
    ASSERT_TRUE(RefineMeshes(job, context, &r).ok());
    const VolumeMesh &a = r.volume, &b = before.volume;
    ASSERT_GT(b.face_triangles.size(), 0u);
    if (!pure) {
      ASSERT_GT(b.prisms.size() + b.pyramids.size(), 0u);
    }
    EXPECT_TRUE(testing::SameBytes(a.tet_regions, b.tet_regions)) << pure;
    EXPECT_TRUE(testing::SameBytes(a.pyramid_regions, b.pyramid_regions)) << pure;
    EXPECT_TRUE(testing::SameBytes(a.prism_regions, b.prism_regions)) << pure;
    EXPECT_TRUE(testing::SameBytes(a.face_triangles, b.face_triangles)) << pure;
    EXPECT_TRUE(testing::SameBytes(a.face_triangle_labels, b.face_triangle_labels)) << pure;
    EXPECT_TRUE(testing::SameBytes(a.face_quads, b.face_quads)) << pure;
    EXPECT_TRUE(testing::SameBytes(a.face_quad_labels, b.face_quad_labels)) << pure;
    MeshResult direct = before;
    SmoothingOptions o = job.smoothing;
    o.threads = 2;
    ASSERT_TRUE(
        SmoothMeshes(direct.mesh_geometry, o, context, &direct.surface, &direct.volume, nullptr)
            .ok());
    EXPECT_TRUE(testing::SameBytes(a.positions, direct.volume.positions)) << pure;
    EXPECT_TRUE(testing::SameBytes(r.surface.positions, direct.surface.positions)) << pure;
  }
}

}  // namespace
}  // namespace mmt
