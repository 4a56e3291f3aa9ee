// The compact wire arrays (proto/mesh_codec): every value round-trips exactly, extremes and
// float specials included; the packing is the one the proto documents; damaged data is
// DataLoss, never a crash or a silently wrong array.
#include "proto/mesh_codec.h"

#include <zstd.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "core/mesh_pipeline.h"
#include "core/status_macros.h"
#include "proto/mesh_messages.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

constexpr int32_t kMin = std::numeric_limits<int32_t>::min(),
                  kMax = std::numeric_limits<int32_t>::max();

std::vector<GridPoint> SomeGridPoints() {
  std::vector<GridPoint> g = {
      {0, 0, 0}, {kMax, kMin, 0}, {kMin, kMax, -1}, {12, 24, 36}, {kMin, kMin, kMin}};
  std::mt19937 rng(3);
  GridPoint p{600, 1200, 48};
  for (int i = 0; i < 3000; ++i) {  // a walk of neighbours, as the sweep makes them
    p.x += static_cast<int32_t>(rng() % 25) - 12;
    p.y += static_cast<int32_t>(rng() % 13) - 6;
    p.z += static_cast<int32_t>(rng() % 3) - 1;
    g.push_back(p);
  }
  return g;
}

TEST(MeshCodec, GridPointsRoundTripExactly) {
  const std::vector<GridPoint> g = SomeGridPoints();
  const std::string packed = PackGridPoints(g.data(), g.size());
  std::vector<GridPoint> back(g.size());
  ASSERT_TRUE(UnpackGridPoints(packed, g.size(), "grid", back.data()).ok());
  EXPECT_TRUE(back == g);
  EXPECT_LT(packed.size(), g.size() * sizeof(GridPoint) / 4) << "neighbours pack small";
}

TEST(MeshCodec, PositionsRoundTripBitForBit) {
  std::vector<Vec3> p = {
      {0.0, -0.0, 1.0},
      {std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
       std::numeric_limits<double>::quiet_NaN()},
      {std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::max(),
       std::numeric_limits<double>::lowest()},
      {std::bit_cast<double>(uint64_t{0x7ff4000000000001}), 1e-300, -1e300}};
  std::mt19937_64 rng(5);
  for (int i = 0; i < 2000; ++i) {
    p.push_back(
        {std::sin(i * 0.01) * 40 + static_cast<double>(rng() % 1000) * 1e-9, i * 0.03125, -17.25});
  }
  const std::string packed = PackPositions(p.data(), p.size());
  std::vector<Vec3> back(p.size());
  ASSERT_TRUE(UnpackPositions(packed, p.size(), "positions", back.data()).ok());
  EXPECT_EQ(std::memcmp(back.data(), p.data(), p.size() * sizeof(Vec3)), 0);
}

TEST(MeshCodec, ElementIdsAndLabelsRoundTripExactly) {
  for (size_t width : {1, 2, 3, 4, 5, 6}) {
    std::vector<int32_t> ids = {kMin, kMax, 0, -1, kMax, kMin};
    std::mt19937 rng(static_cast<unsigned>(width));
    int32_t base = 1000;
    for (int i = 0; i < 1500; ++i) {
      base += static_cast<int32_t>(rng() % 7);
      for (size_t j = 0; j < width; ++j)
        ids.push_back(base + static_cast<int32_t>(rng() % 300) - 150);
    }
    ids.resize(ids.size() / width * width);
    const size_t n = ids.size() / width;
    std::vector<int32_t> back(ids.size());
    ASSERT_TRUE(
        UnpackElementIds(PackElementIds(ids.data(), n, width), n, width, "ids", back.data()).ok());
    EXPECT_TRUE(back == ids) << width;
    std::fill(back.begin(), back.end(), 7);
    ASSERT_TRUE(
        UnpackLabels(PackLabels(ids.data(), n, width), n, width, "labels", back.data()).ok());
    EXPECT_TRUE(back == ids) << width;
  }
}

// The layout the proto states, decoded here by hand: zstd frame, byte planes, zigzag deltas.
TEST(MeshCodec, PackingIsTheDocumentedOne) {
  const std::vector<GridPoint> g = {{5, -3, 0}, {7, -3, -2}};
  const std::string packed = PackGridPoints(g.data(), g.size());
  std::vector<uint8_t> planes(6 * 4);
  ASSERT_EQ(ZSTD_decompress(planes.data(), planes.size(), packed.data(), packed.size()),
            planes.size());
  // Residuals: 5, -3, 0, then 2, 0, -2; zigzag 10, 5, 0, 4, 0, 3; plane 0 holds the low bytes.
  const std::vector<uint8_t> low = {10, 5, 0, 4, 0, 3};
  EXPECT_TRUE(std::vector<uint8_t>(planes.begin(), planes.begin() + 6) == low);
  EXPECT_TRUE(std::all_of(planes.begin() + 6, planes.end(), [](uint8_t b) { return b == 0; }));
  // Element ids: the first against the previous element's first, the rest against their first.
  const std::vector<int32_t> tris = {10, 11, 9, 12, 10, 13};
  const std::string ids = PackElementIds(tris.data(), 2, 3);
  ASSERT_EQ(ZSTD_decompress(planes.data(), planes.size(), ids.data(), ids.size()), planes.size());
  const std::vector<uint8_t> residuals = {20, 2, 1, 4, 3, 2};  // 10, 1, -1; 2, -2, 1
  EXPECT_TRUE(std::vector<uint8_t>(planes.begin(), planes.begin() + 6) == residuals);
}

TEST(MeshCodec, DamagedDataIsDataLoss) {
  const std::vector<GridPoint> g = SomeGridPoints();
  const std::string packed = PackGridPoints(g.data(), g.size());
  std::vector<GridPoint> back(g.size() + 1);
  EXPECT_EQ(UnpackGridPoints(packed, g.size() + 1, "grid", back.data()).code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(UnpackGridPoints(packed, g.size() - 1, "grid", back.data()).code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(
      UnpackGridPoints(packed.substr(0, packed.size() / 2), g.size(), "grid", back.data()).code(),
      absl::StatusCode::kDataLoss);
  EXPECT_EQ(UnpackGridPoints("not zstd at all", g.size(), "grid", back.data()).code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(UnpackGridPoints("", 1, "grid", back.data()).code(), absl::StatusCode::kDataLoss);
  std::string flipped = packed;
  flipped[flipped.size() / 2] ^= 0x55;
  // A flipped byte inside the frame: zstd's checks may not catch every one, but the result is
  // either DataLoss or exactly the right number of points, never a crash.
  (void)UnpackGridPoints(flipped, g.size(), "grid", back.data());
  Vec3 p[2];
  EXPECT_EQ(UnpackPositions(packed, 2, "positions", p).code(), absl::StatusCode::kDataLoss);
}

// A server's compact blocks that lie (counts, order, ids, mixed encodings) are DataLoss at the
// client, never a crash or a wrong mesh.
TEST(MeshCodec, AssemblerRefusesBadCompactBlocks) {
  VolumeGeometry g;
  g.dims = {4, 4, 4};
  const GridTransform transform(g);
  const std::vector<GridPoint> grid = {{0, 0, 0}, {12, 0, 0}, {0, 12, 0}, {0, 0, 12}};
  auto vertices = [&](int64_t first, int64_t count) {
    v1::MeshResponse r;
    r.mutable_surface_vertices()->set_first_vertex(first);
    r.mutable_surface_vertices()->set_count(count);
    r.mutable_surface_vertices()->set_packed_grid(PackGridPoints(grid.data(), grid.size()));
    return r;
  };
  auto triangles = [&](std::vector<int32_t> ids, int64_t count) {
    const std::vector<int32_t> labels(2 * ids.size() / 3, 1);
    v1::MeshResponse r;
    v1::SurfaceTriangles* t = r.mutable_surface_triangles();
    t->set_count(count);
    t->set_packed_vertices(PackElementIds(ids.data(), ids.size() / 3, 3));
    t->set_packed_labels(PackLabels(labels.data(), ids.size() / 3, 2));
    return r;
  };
  // Decoded at Finish, or as they come (reserved; 1 voxel reserves less than the 4 vertices
  // need, 64 voxels more): the same verdicts.
  int64_t reserve = 0;
  auto finish = [&](std::vector<v1::MeshResponse> blocks) {
    MeshAssembler a(transform);
    if (reserve > 0) a.ReserveFor(reserve, true, false);
    for (v1::MeshResponse& b : blocks) {
      if (absl::Status s = a.Add(std::move(b)); !s.ok()) return s;
    }
    return a.Finish(2);
  };
  for (int64_t r : {0, 1, 64}) {  // the good case: positions through the map
    MeshAssembler a(transform);
    if (r > 0) a.ReserveFor(r, true, false);  // 1: vertices at Finish, triangles as they come
    ASSERT_TRUE(a.Add(vertices(0, 4)).ok());
    ASSERT_TRUE(a.Add(triangles({0, 1, 2, 1, 3, 2}, 2)).ok());
    ASSERT_TRUE(a.Finish(2).ok());
    const InterfaceMesh& m = a.surfaces()[0];
    ASSERT_EQ(m.num_vertices(), 4u);
    EXPECT_EQ(m.positions[1], transform(grid[1]));
    EXPECT_TRUE(m.grid[3] == grid[3]);
    EXPECT_EQ(m.triangles[1], (Triangle{1, 3, 2}));
  }
  for (int64_t r : {0, 64}) {  // grid points not kept (a whole volume's call): no grid array
    MeshAssembler a(transform, /*keep_grid=*/false);
    if (r > 0) a.ReserveFor(r, true, false);
    ASSERT_TRUE(a.Add(vertices(0, 4)).ok());
    ASSERT_TRUE(a.Add(triangles({0, 1, 2, 1, 3, 2}, 2)).ok());
    ASSERT_TRUE(a.Finish(2).ok());
    const InterfaceMesh& m = a.surfaces()[0];
    ASSERT_EQ(m.num_vertices(), 4u);
    for (size_t i = 0; i < grid.size(); ++i) EXPECT_EQ(m.positions[i], transform(grid[i]));
    EXPECT_TRUE(m.grid.empty());
  }
  for (int64_t r : {0, 1, 64}) {
    reserve = r;
    EXPECT_EQ(finish({vertices(0, 5)}).code(), absl::StatusCode::kDataLoss);   // count too big
    EXPECT_EQ(finish({vertices(0, 3)}).code(), absl::StatusCode::kDataLoss);   // too small
    EXPECT_EQ(finish({vertices(1, 4)}).code(), absl::StatusCode::kDataLoss);   // out of order
    EXPECT_EQ(finish({vertices(0, -4)}).code(), absl::StatusCode::kDataLoss);  // negative
    EXPECT_EQ(finish({vertices(0, 4), triangles({0, 1, 4}, 1)}).code(), absl::StatusCode::kDataLoss);
    EXPECT_EQ(finish({vertices(0, 4), triangles({0, -1, 2}, 1)}).code(), absl::StatusCode::kDataLoss);
    EXPECT_EQ(finish({vertices(0, 4), triangles({0, 1, 2, 3, 2, 4}, 2)}).code(), absl::StatusCode::kDataLoss);
    EXPECT_EQ(finish({triangles({0, 1, 2}, 1), vertices(0, 4)}).code(), absl::StatusCode::kDataLoss);
    EXPECT_EQ(finish({vertices(0, 4), triangles({0, 1, 2}, 2)}).code(), absl::StatusCode::kDataLoss);
    v1::MeshResponse plain;
    plain.mutable_surface_vertices()->set_first_vertex(4);
    plain.mutable_surface_vertices()->set_positions(std::string(24, '\0'));
    EXPECT_EQ(finish({vertices(0, 4), plain}).code(), absl::StatusCode::kDataLoss);  // mixed
  }
  // Grid points alone, and no map to turn them into positions: the client's own error.
  MeshAssembler no_map;
  EXPECT_EQ(no_map.Add(vertices(0, 4)).code(), absl::StatusCode::kInternal);
}

// Blocks decoded as they come on several threads land where one thread puts them: the same
// meshes as decoding them all at Finish; a bad block among many is still DataLoss.
TEST(MeshCodec, AssemblerDecodesOnSeveralThreadsAlike) {
  VolumeGeometry g;
  g.dims = {64, 64, 64};
  const GridTransform transform(g);
  std::mt19937 rng(7);
  constexpr size_t kVertices = 3000, kTriangles = 6000, kPer = 37;  // many small blocks
  std::vector<GridPoint> grid(kVertices);
  for (GridPoint& p : grid) {
    p = {static_cast<int32_t>(rng() % 768), static_cast<int32_t>(rng() % 768),
         static_cast<int32_t>(rng() % 768)};
  }
  std::vector<int32_t> ids(3 * kTriangles), labels(2 * kTriangles);
  for (size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<int32_t>(rng() % kVertices);
  for (int32_t& l : labels) l = static_cast<int32_t>(rng() % 9);
  auto blocks = [&](int32_t bad_id_at) {
    std::vector<v1::MeshResponse> out;
    for (size_t i = 0; i < kVertices; i += kPer) {
      const size_t m = std::min(kPer, kVertices - i);
      v1::MeshResponse r;
      r.mutable_surface_vertices()->set_first_vertex(static_cast<int64_t>(i));
      r.mutable_surface_vertices()->set_count(static_cast<int64_t>(m));
      r.mutable_surface_vertices()->set_packed_grid(PackGridPoints(grid.data() + i, m));
      out.push_back(std::move(r));
    }
    std::vector<int32_t> t = ids;
    if (bad_id_at >= 0) t[static_cast<size_t>(bad_id_at)] = static_cast<int32_t>(kVertices);
    for (size_t i = 0; i < kTriangles; i += kPer) {
      const size_t m = std::min(kPer, kTriangles - i);
      v1::MeshResponse r;
      v1::SurfaceTriangles* b = r.mutable_surface_triangles();
      b->set_first_triangle(static_cast<int64_t>(i));
      b->set_count(static_cast<int64_t>(m));
      b->set_packed_vertices(PackElementIds(t.data() + 3 * i, m, 3));
      b->set_packed_labels(PackLabels(labels.data() + 2 * i, m, 2));
      out.push_back(std::move(r));
    }
    return out;
  };
  // decoders 0: no reservation (all at Finish).
  auto assemble = [&](int decoders, int32_t bad_id_at, InterfaceMesh* mesh) {
    MeshAssembler a(transform);
    if (decoders > 0) a.ReserveFor(static_cast<int64_t>(kTriangles), true, false, decoders);
    for (v1::MeshResponse& b : blocks(bad_id_at)) {
      if (absl::Status s = a.Add(std::move(b)); !s.ok()) return s;
    }
    if (absl::Status s = a.Finish(2); !s.ok()) return s;
    *mesh = std::move(a.surfaces()[0]);
    return absl::OkStatus();
  };
  InterfaceMesh at_finish;
  ASSERT_TRUE(assemble(0, -1, &at_finish).ok());
  ASSERT_EQ(at_finish.num_triangles(), kTriangles);
  for (size_t i = 0; i < kVertices; ++i) ASSERT_EQ(at_finish.positions[i], transform(grid[i]));
  for (int decoders : {1, 3}) {
    InterfaceMesh m;
    ASSERT_TRUE(assemble(decoders, -1, &m).ok());
    ASSERT_EQ(m.num_vertices(), kVertices);
    ASSERT_EQ(m.num_triangles(), kTriangles);
    EXPECT_EQ(std::memcmp(m.positions.data(), at_finish.positions.data(), kVertices * sizeof(Vec3)), 0);
    EXPECT_EQ(std::memcmp(m.grid.data(), at_finish.grid.data(), kVertices * sizeof(GridPoint)), 0);
    EXPECT_EQ(std::memcmp(m.triangles.data(), at_finish.triangles.data(), kTriangles * sizeof(Triangle)), 0);
    EXPECT_EQ(std::memcmp(m.labels.data(), at_finish.labels.data(), kTriangles * sizeof(LabelPair)), 0);
    InterfaceMesh bad;
    EXPECT_EQ(assemble(decoders, 3 * 4321 + 1, &bad).code(), absl::StatusCode::kDataLoss);
  }
}

// Streamed chunks packed on several threads give the messages one thread sends, byte for
// byte and in the same order, whole volumes and pieces, with blocks cut small (several a chunk)
// and some packed over the bound (split as on one thread).
TEST(MeshCodec, ChunksPackedOnSeveralThreadsAreTheSameMessages) {
  struct Recorder final : ResponseWriter {
    absl::Status Send(v1::MeshResponse r) override {
      messages.push_back(r.SerializeAsString());
      return absl::OkStatus();
    }
    std::vector<std::string> messages;
  };
  // Every chunk to one encoder per packing thread count.
  struct Fanout final : MeshSink {
    absl::Status OnSurfaceChunk(const SurfaceChunk& c) override {
      for (MeshEncoder* e : encoders) MMT_RETURN_IF_ERROR(e->SurfaceChunk(c, *transform));
      return absl::OkStatus();
    }
    absl::Status OnVolumeChunk(const VolumeChunk& c) override {
      for (MeshEncoder* e : encoders) MMT_RETURN_IF_ERROR(e->VolumeChunk(c, *transform));
      return absl::OkStatus();
    }
    std::vector<MeshEncoder*> encoders;
    const GridTransform* transform = nullptr;
  };
  const LabelVolume v = testing::RandomVolume({14, 12, 16}, {0, 1, 2, 3}, LabelType::kUint8, 5);
  const GridTransform transform(v.geometry());
  for (const uint32_t max_bytes : {300u, 64u << 10}) {
    for (const bool piece : {false, true}) {
      std::vector<Recorder> out(3);
      std::vector<std::unique_ptr<MeshEncoder>> encoders;
      Fanout sink;
      sink.transform = &transform;
      for (int k = 0; k < 3; ++k) {
        encoders.push_back(std::make_unique<MeshEncoder>(&out[k], max_bytes, piece,
                                                         v1::MESH_ENCODING_COMPACT,
                                                         /*pack_threads=*/k == 0 ? 1 : 2 * k));
        sink.encoders.push_back(encoders.back().get());
      }
      MeshOptions o;
      o.volume = true;
      o.threads = 2;
      if (piece) o.piece = SlicePiece{4, 12};
      ExecutionContext context;
      auto pipeline = MeshPipeline::Create(v.geometry(), v.type(), o, &sink, &context).value();
      for (int64_t k = piece ? 4 : 0; k < (piece ? 12 : v.geometry().dims[2]); ++k) {
        ASSERT_TRUE(pipeline->AddSlice(SliceRef{v.slice(k), nullptr}).ok());
      }
      ASSERT_TRUE(pipeline->Finish().ok());
      ASSERT_GT(out[0].messages.size(), max_bytes < 1000 ? 100u : 20u);  // several per chunk
      for (int k = 1; k < 3; ++k) {
        ASSERT_EQ(out[k].messages.size(), out[0].messages.size()) << max_bytes << " " << piece;
        for (size_t i = 0; i < out[0].messages.size(); ++i) {
          ASSERT_EQ(out[k].messages[i], out[0].messages[i]) << "message " << i << ", " << max_bytes;
        }
      }
    }
  }
}

}  // namespace
}  // namespace mmt
