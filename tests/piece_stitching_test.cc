// A volume meshed in z-pieces (each by its own sweep, as separate servers would) and stitched
// by grid point gives the very meshes of meshing it at once, and pieces that do not fit are
// refused.
#include "core/sweep/piece_stitching.h"

#include <cstring>
#include <utility>
#include <vector>

#include "core/mesh_pipeline.h"
#include "core/sweep/mesh_sink.h"
#include "gtest/gtest.h"
#include "tests/piece_support.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

using testing::MeshInPieces;
using testing::MeshPiece;

TEST(SplitIntoPieces, CoversTheVolumeWithSharedSlicesAndBalancedLayers) {
  for (int64_t slices : {2, 3, 4, 7, 10, 101}) {
    for (int count : {1, 2, 3, 5, 8}) {
      const std::vector<SlicePiece> p = SplitIntoPieces(slices, count);
      ASSERT_EQ(static_cast<int64_t>(p.size()), std::min<int64_t>(count, slices - 1)) << slices << " " << count;
      EXPECT_EQ(p.front().first_slice, 0);
      EXPECT_EQ(p.back().end_slice, slices);
      int64_t least = slices, most = 0;
      for (size_t i = 0; i < p.size(); ++i) {
        EXPECT_TRUE(ValidatePiece(p[i], slices).ok());
        if (i > 0) {
          EXPECT_EQ(p[i].first_slice, p[i - 1].end_slice - 1);
        }
        least = std::min(least, p[i].end_slice - p[i].first_slice - 1);
        most = std::max(most, p[i].end_slice - p[i].first_slice - 1);
      }
      EXPECT_LE(most - least, 1);
    }
  }
}

TEST(PieceStitching, PiecesStitchIntoTheWholeVolumesMeshesByteForByte) {
  std::vector<LabelVolume> volumes;
  volumes.push_back(testing::RandomVolume({11, 9, 13}, {0, 1, 2, 3, 4, 5}, LabelType::kUint8, 31));
  volumes.push_back(testing::RandomVolume({7, 12, 6}, {3, 60000}, LabelType::kUint16, 32));
  VolumeGeometry g;
  g.dims = {20, 18, 17};
  g.spacing = {0.3, 0.25, 0.7};
  g.origin = {-3, 5, 1.5};
  g.direction = {1, 0, 0, 0, -1, 0, 0, 0, 1};  // reverses orientation: mirrored pieces
  volumes.push_back(testing::MakeVolume(g, LabelType::kInt32, [](int64_t i, int64_t j, int64_t k) {
    return (i - 10) * (i - 10) + (j - 9) * (j - 9) + (k - 8) * (k - 8) < 40 ? 5 : (i + k) % 7 == 0 ? -7 : 0;
  }));
  for (const LabelVolume& v : volumes) {
    for (bool pure_tets : {false, true}) {
      MeshOptions o;
      o.threads = 2;
      o.volume = true;
      o.pure_tets = pure_tets;
      o.exclude = {};
      ExecutionContext context;
      const MeshResult whole = MeshVolume(v, o, context).value();
      for (int count : {1, 2, 3, 5, 40}) {
        SCOPED_TRACE(::testing::Message() << v.geometry().dims[2] << " slices, " << count << " pieces, pure tets " << pure_tets);
        absl::StatusOr<MeshResult> pieces = MeshInPieces(v, o, count);
        ASSERT_TRUE(pieces.ok()) << pieces.status();
        EXPECT_EQ(testing::FirstDifference(*pieces, whole), "");
        EXPECT_GT(pieces->volume.num_cells(), 0u);
      }
    }
  }
}

// A piece above the first starts with the vertices of its first slice; the piece below ends
// with them; each stays within its slices, and neither has box faces on the cut.
TEST(PieceStitching, APieceListsItsSharedSliceFirstAndLast) {
  const LabelVolume v = testing::RandomVolume({8, 8, 9}, {0, 1, 2}, LabelType::kUint8, 5);
  const std::vector<SlicePiece> layout = SplitIntoPieces(9, 2);  // [0, 5) and [4, 9)
  ASSERT_EQ(layout[1].first_slice, 4);
  const MeshResult below = MeshPiece(v, MeshOptions{}, layout[0]).value();
  const MeshResult above = MeshPiece(v, MeshOptions{}, layout[1]).value();
  size_t first = 0, last = 0;
  while (first < above.surface.grid.size() && above.surface.grid[first].z == 48) ++first;
  while (last < below.surface.grid.size() && below.surface.grid[below.surface.grid.size() - 1 - last].z == 48) ++last;
  EXPECT_GT(first, 0u);
  EXPECT_EQ(first, last);
  for (const GridPoint& g : above.surface.grid) EXPECT_GE(g.z, 48);
  for (const GridPoint& g : below.surface.grid) EXPECT_LE(g.z, 48);
  // No box faces on the cut: no triangle of either piece lies in the plane z = 4 with the outside.
  for (const MeshResult* m : {&below, &above}) {
    for (size_t t = 0; t < m->surface.num_triangles(); ++t) {
      const Triangle& tri = m->surface.triangles[t];
      const bool in_cut = m->surface.grid[tri[0]].z == 48 && m->surface.grid[tri[1]].z == 48 &&
                          m->surface.grid[tri[2]].z == 48;
      EXPECT_FALSE(in_cut && m->surface.labels[t][1] == kOutsideLabel);
    }
  }
}

TEST(PieceStitching, PiecesThatDoNotFitAreRefused) {
  const LabelVolume v = testing::RandomVolume({8, 7, 10}, {0, 1, 2}, LabelType::kUint8, 9);
  const std::vector<SlicePiece> layout = SplitIntoPieces(10, 3);
  std::vector<InterfaceMesh> pieces;
  for (const SlicePiece& p : layout) pieces.push_back(MeshPiece(v, MeshOptions{}, p).value().surface);
  {
    std::vector<InterfaceMesh> copy = pieces;
    copy[1].grid.clear();  // no grid points
    EXPECT_EQ(StitchSurfacePieces(std::move(copy), layout).status().code(), absl::StatusCode::kDataLoss);
  }
  {
    std::vector<InterfaceMesh> copy = pieces;
    copy[2].positions[0][0] += 1e-9;  // a shared vertex moved
    EXPECT_EQ(StitchSurfacePieces(std::move(copy), layout).status().code(), absl::StatusCode::kDataLoss);
  }
  {
    std::vector<InterfaceMesh> copy = pieces;
    std::swap(copy[0], copy[1]);  // out of order
    EXPECT_EQ(StitchSurfacePieces(std::move(copy), layout).status().code(), absl::StatusCode::kDataLoss);
  }
  {
    std::vector<InterfaceMesh> copy = pieces;
    copy.pop_back();
    EXPECT_EQ(StitchSurfacePieces(std::move(copy), layout).status().code(), absl::StatusCode::kDataLoss);
  }
  EXPECT_TRUE(StitchSurfacePieces(pieces, layout).ok());
}

TEST(PieceStitching, PieceOptionsAndSlicesAreChecked) {
  const LabelVolume v = testing::RandomVolume({6, 6, 8}, {0, 1}, LabelType::kUint8, 4);
  MeshOptions o;
  o.downsample = 2;
  EXPECT_EQ(MeshPiece(v, o, {0, 4}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MeshPiece(v, MeshOptions{}, {3, 4}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MeshPiece(v, MeshOptions{}, {5, 9}).status().code(), absl::StatusCode::kInvalidArgument);
  MeshOptions whole;
  whole.piece = SlicePiece{0, 8};
  ExecutionContext context;
  EXPECT_EQ(MeshVolume(v, whole, context).status().code(), absl::StatusCode::kInvalidArgument);
  // A piece fed past its end.
  MeshBuilder sink{GridTransform(v.geometry())};
  MeshOptions p;
  p.piece = SlicePiece{2, 5};
  auto pipeline = MeshPipeline::Create(v.geometry(), v.type(), p, &sink, &context).value();
  for (int64_t k = 2; k < 5; ++k) ASSERT_TRUE(pipeline->AddSlice(SliceRef{v.slice(k), nullptr}).ok());
  EXPECT_FALSE(pipeline->AddSlice(SliceRef{v.slice(5), nullptr}).ok());
}

}  // namespace
}  // namespace mmt
