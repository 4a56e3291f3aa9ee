// The pipeline around the sweep: mode downsampling, cropping, and incremental delivery.
#include <cstring>
#include <memory>

#include "core/execution_context.h"
#include "core/grid/grid_transform.h"
#include "core/grid/mode_downsample.h"
#include "core/mesh_pipeline.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

TEST(ModeDownsample, MostFrequentLabelWithSmallestLabelOnTies) {
  VolumeGeometry g;
  g.dims = {4, 4, 4};
  g.spacing = {0.5, 1.0, 2.0};
  g.origin = {10, 20, 30};
  // Block (0,0,0): four 7s and four 3s, a tie that 3 wins. Block (1,0,0): five 9s, 1, 2, 1.
  // Block (0,1,0): all 4. Others: 0.
  const int32_t second[8] = {9, 9, 9, 1, 9, 2, 9, 1};
  const LabelVolume v = testing::MakeVolume(g, LabelType::kUint8, [&](int64_t i, int64_t j, int64_t k) {
    const int local = (i % 2) + 2 * (j % 2) + 4 * (k % 2);
    if (k >= 2) return 0;
    if (j < 2 && i < 2) return (i + j + k) % 2 == 0 ? 7 : 3;
    if (j < 2) return second[local];
    if (i < 2) return 4;
    return 0;
  });
  const VolumeGeometry out = DownsampledGeometry(g, 2).value();
  EXPECT_EQ(out.dims, (std::array<int64_t, 3>{2, 2, 2}));
  EXPECT_EQ(out.spacing, (std::array<double, 3>{1.0, 2.0, 4.0}));
  EXPECT_EQ(out.origin, (std::array<double, 3>{10.25, 20.5, 31.0}));  // first block's centre
  ModeDownsampler d(g, LabelType::kUint8, 2);
  EXPECT_EQ(d.AddSlice(v.slice(0)), nullptr);
  const auto slice = d.AddSlice(v.slice(1));
  ASSERT_NE(slice, nullptr);
  EXPECT_EQ(*slice, (std::vector<uint8_t>{3, 9, 4, 0}));
  EXPECT_EQ(d.AddSlice(v.slice(2)), nullptr);
  EXPECT_EQ(*d.AddSlice(v.slice(3)), (std::vector<uint8_t>{0, 0, 0, 0}));
}

TEST(ModeDownsample, MeshOfDownsampledVolumeIsClosed) {
  VolumeGeometry g;
  g.dims = {31, 30, 29};  // trailing voxels dropped
  const LabelVolume v = testing::RandomVolume(g.dims, {0, 1, 2, 3}, LabelType::kUint16, 8);
  MeshOptions o;
  o.downsample = 3;
  ExecutionContext context;
  const MeshResult r = MeshVolume(v, o, context).value();
  EXPECT_EQ(r.mesh_geometry.dims, (std::array<int64_t, 3>{10, 10, 9}));
  EXPECT_EQ(testing::CheckRegionsClosed(r.surface), "");
  EXPECT_EQ(testing::CheckNoDuplicatePositions(r.surface), "");
}

TEST(Crop, EqualsMeshingTheCutOutVolume) {
  const LabelVolume v = testing::RandomVolume({20, 18, 16}, {1, 4, 6}, LabelType::kUint8, 12);
  const CropBox box{{3, 2, 5}, {17, 11, 13}};
  VolumeGeometry cut_geometry = CroppedGeometry(v.geometry(), box).value();
  const LabelVolume cut = testing::MakeVolume(cut_geometry, LabelType::kUint8, [&](int64_t i, int64_t j, int64_t k) {
    return v.Get(i + box.begin[0], j + box.begin[1], k + box.begin[2]);
  });
  ExecutionContext context;
  MeshOptions o;
  o.crop = box;
  const MeshResult a = MeshVolume(v, o, context).value();
  const MeshResult b = MeshVolume(cut, MeshOptions{}, context).value();
  ASSERT_EQ(a.surface.num_triangles(), b.surface.num_triangles());
  ASSERT_EQ(a.surface.num_vertices(), b.surface.num_vertices());
  EXPECT_EQ(std::memcmp(a.surface.positions.data(), b.surface.positions.data(),
                        a.surface.positions.size() * sizeof(Vec3)), 0);
  EXPECT_EQ(std::memcmp(a.surface.triangles.data(), b.surface.triangles.data(),
                        a.surface.triangles.size() * sizeof(Triangle)), 0);
}

TEST(Crop, ParsesOpenBoundsAndRejectsBadBoxes) {
  const std::array<int64_t, 3> dims = {10, 20, 30};
  const CropBox box = ParseCropBox("2:,:5,3:7", dims).value();
  EXPECT_EQ(box.begin, (std::array<int64_t, 3>{2, 0, 3}));
  EXPECT_EQ(box.end, (std::array<int64_t, 3>{10, 5, 7}));
  EXPECT_FALSE(ParseCropBox("1:2,3:4", dims).ok());
  EXPECT_FALSE(ParseCropBox("a:2,3:4,5:6", dims).ok());
  VolumeGeometry g;
  g.dims = dims;
  EXPECT_FALSE(CroppedGeometry(g, {{0, 0, 0}, {11, 5, 5}}).ok());
  EXPECT_FALSE(CroppedGeometry(g, {{4, 0, 0}, {4, 5, 5}}).ok());
}

// Records when chunks arrive relative to the slices fed in.
class RecordingSink : public MeshSink {
 public:
  absl::Status OnSurfaceChunk(const SurfaceChunk& chunk) override {
    EXPECT_EQ(chunk.slab, static_cast<int64_t>(slabs_.size())) << "chunks out of order";
    slabs_.push_back(chunk.slab);
    arrived_after_slice_.push_back(slices_fed);
    return absl::OkStatus();
  }
  int64_t slices_fed = 0;
  std::vector<int64_t> slabs_, arrived_after_slice_;
};

TEST(IncrementalSweep, ChunksLeaveAsSlicesArriveAndSlicesAreReleased) {
  const LabelVolume v = testing::RandomVolume({24, 20, 40}, {0, 1, 2}, LabelType::kUint8, 3);
  for (int threads : {1, 2, 4}) {
    RecordingSink sink;
    ExecutionContext context;
    MeshOptions o;
    o.threads = threads;
    auto pipeline = MeshPipeline::Create(v.geometry(), v.type(), o, &sink, &context).value();
    std::vector<std::weak_ptr<std::vector<uint8_t>>> slices;
    size_t most_alive = 0;
    for (int64_t k = 0; k < v.geometry().dims[2]; ++k) {
      auto copy = std::make_shared<std::vector<uint8_t>>(v.slice(k), v.slice(k) + v.slice_bytes());
      slices.push_back(copy);
      sink.slices_fed = k + 1;
      ASSERT_TRUE(pipeline->AddSlice(SliceRef{copy->data(), copy}).ok());
      copy.reset();
      size_t alive = 0;
      for (const auto& w : slices) alive += !w.expired();
      most_alive = std::max(most_alive, alive);
      // At most 2 * threads slabs in flight: older ones have been delivered already.
      EXPECT_GE(static_cast<int64_t>(sink.slabs_.size()), k - 2 * threads) << "slice " << k;
    }
    ASSERT_TRUE(pipeline->Finish().ok());
    ASSERT_EQ(sink.slabs_.size(), 39u);
    EXPECT_LT(sink.arrived_after_slice_.front(), 40) << "first chunk only after the upload";
    EXPECT_LE(most_alive, static_cast<size_t>(2 * threads + 2)) << "slices held: " << threads;
    for (const auto& w : slices) EXPECT_TRUE(w.expired()) << "a slice outlived the sweep";
  }
}

// The streaming sweep (chunks as slices arrive) and the in-memory two-pass extraction number
// and order everything the same way.
TEST(IncrementalSweep, StreamingAndInMemoryMeshesAreIdentical) {
  std::vector<LabelVolume> volumes;
  volumes.push_back(testing::RandomVolume({17, 13, 11}, {0, 1, 2, 3, 4, 5, 6, 7}, LabelType::kUint8, 21));
  volumes.push_back(testing::RandomVolume({9, 23, 14}, {3, 60000}, LabelType::kUint16, 22));
  VolumeGeometry g;
  g.dims = {30, 26, 22};
  volumes.push_back(testing::MakeVolume(g, LabelType::kInt32, [](int64_t i, int64_t j, int64_t k) {
    return (i - 15) * (i - 15) + (j - 13) * (j - 13) + (k - 11) * (k - 11) < 80 ? 5 : (i + j) % 9 == 0 ? -7 : 0;
  }));
  for (const LabelVolume& v : volumes) {
    ExecutionContext context;
    const MeshResult direct = MeshVolume(v, MeshOptions{}, context).value();
    for (int threads : {1, 3}) {
      MeshBuilder sink{GridTransform(v.geometry())};
      MeshOptions o;
      o.threads = threads;
      auto p = MeshPipeline::Create(v.geometry(), v.type(), o, &sink, &context).value();
      for (int64_t k = 0; k < v.geometry().dims[2]; ++k) ASSERT_TRUE(p->AddSlice(SliceRef{v.slice(k), nullptr}).ok());
      ASSERT_TRUE(p->Finish().ok());
      const InterfaceMesh& streamed = sink.surface();
      ASSERT_EQ(streamed.num_vertices(), direct.surface.num_vertices());
      ASSERT_EQ(streamed.num_triangles(), direct.surface.num_triangles());
      EXPECT_EQ(std::memcmp(streamed.positions.data(), direct.surface.positions.data(),
                            streamed.positions.size() * sizeof(Vec3)), 0);
      EXPECT_EQ(std::memcmp(streamed.triangles.data(), direct.surface.triangles.data(),
                            streamed.triangles.size() * sizeof(Triangle)), 0);
      EXPECT_EQ(std::memcmp(streamed.labels.data(), direct.surface.labels.data(),
                            streamed.labels.size() * sizeof(LabelPair)), 0);
    }
  }
}

TEST(IncrementalSweep, TooFewOrTooManySlicesAreErrors) {
  const LabelVolume v = testing::RandomVolume({6, 6, 5}, {0, 1}, LabelType::kUint8, 3);
  MeshBuilder sink{GridTransform(v.geometry())};
  ExecutionContext context;
  auto p = MeshPipeline::Create(v.geometry(), v.type(), MeshOptions{}, &sink, &context).value();
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(p->AddSlice(SliceRef{v.slice(k), nullptr}).ok());
  const absl::Status early = p->Finish();
  EXPECT_EQ(early.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(early.message().find("3 of 5"), absl::string_view::npos) << early;
  auto q = MeshPipeline::Create(v.geometry(), v.type(), MeshOptions{}, &sink, &context).value();
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(q->AddSlice(SliceRef{v.slice(k), nullptr}).ok());
  EXPECT_FALSE(q->AddSlice(SliceRef{v.slice(0), nullptr}).ok());
}

}  // namespace
}  // namespace mmt
