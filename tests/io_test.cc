// Every writer's output read back by an independent reader; image files round-trip.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/execution_context.h"
#include "core/io/image_io.h"
#include "core/io/surface_writers.h"
#include "core/measure/mesh_statistics.h"
#include "core/mesh_pipeline.h"
#include "gtest/gtest.h"
#include "tests/mesh_readers.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

using testing::ReadMesh;

InterfaceMesh MakeMesh() {
  LabelVolume v = testing::RandomVolume({9, 8, 7}, {0, 2, 5, 9}, LabelType::kUint8, 4);
  VolumeGeometry g = v.geometry();
  g.spacing = {0.3, 0.7, 1.1};
  g.origin = {1.5, -2.25, 7.0};
  LabelVolume w = LabelVolume::Create(g, v.type()).value();
  std::memcpy(w.mutable_bytes().data(), v.bytes().data(), v.bytes().size());
  ExecutionContext context;
  return MeshVolume(w, MeshOptions{}, context).value().surface;
}

std::vector<int32_t> FlatTriangles(const InterfaceMesh& m) {
  std::vector<int32_t> out;
  for (const Triangle& t : m.triangles) out.insert(out.end(), t.begin(), t.end());
  return out;
}

void ExpectSameMesh(const InterfaceMesh& m, const ReadMesh& r, bool exact_points) {
  ASSERT_EQ(r.points.size(), m.num_vertices());
  for (size_t v = 0; v < m.num_vertices(); ++v) {
    for (int a = 0; a < 3; ++a) {
      if (exact_points) {
        ASSERT_EQ(r.points[v][a], m.positions[v][a]) << "vertex " << v;
      } else {
        ASSERT_NEAR(r.points[v][a], m.positions[v][a], 1e-5) << "vertex " << v;
      }
    }
  }
  ASSERT_EQ(r.cells.size(), m.num_triangles());
}

class SurfaceFiles : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("io"); }
  std::string Path(const std::string& name) { return dir_ + "/" + name; }
  std::string dir_;
};

TEST_F(SurfaceFiles, VtuAndVtkHoldTrianglesAndLabelPairs) {
  const InterfaceMesh m = MakeMesh();
  for (const std::string name : {"s.vtu", "s.vtk"}) {
    ASSERT_TRUE(WriteInterfaceMesh(Path(name), m).ok());
    absl::StatusOr<ReadMesh> r = name == "s.vtu" ? testing::ReadVtuFile(Path(name))
                                                 : testing::ReadLegacyVtkFile(Path(name));
    ASSERT_TRUE(r.ok()) << r.status();
    ExpectSameMesh(m, *r, true);
    std::vector<int32_t> tris;
    for (const auto& c : r->cells) tris.insert(tris.end(), c.begin(), c.end());
    EXPECT_EQ(tris, FlatTriangles(m)) << name;
    for (int t : r->cell_types) ASSERT_EQ(t, 5);
    const std::vector<int32_t>& labels = r->cell_data.at("labels");
    ASSERT_EQ(labels.size(), 2 * m.num_triangles());
    EXPECT_EQ(std::memcmp(labels.data(), m.labels.data(), labels.size() * 4), 0) << name;
  }
}

TEST_F(SurfaceFiles, PlyHoldsLabelFaceProperties) {
  const InterfaceMesh m = MakeMesh();
  ASSERT_TRUE(WriteInterfaceMesh(Path("s.ply"), m).ok());
  absl::StatusOr<ReadMesh> r = testing::ReadPlyFile(Path("s.ply"));
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectSameMesh(m, *r, true);
  for (size_t t = 0; t < m.num_triangles(); ++t) {
    ASSERT_EQ(r->cells[t], std::vector<int32_t>(m.triangles[t].begin(), m.triangles[t].end()));
    ASSERT_EQ(r->cell_data.at("label0")[t], m.labels[t][0]);
    ASSERT_EQ(r->cell_data.at("label1")[t], m.labels[t][1]);
  }
}

TEST_F(SurfaceFiles, MshHasOnePhysicalSurfacePerLabelPair) {
  const InterfaceMesh m = MakeMesh();
  for (bool binary : {false, true}) {
    const std::string path = Path(binary ? "b.msh" : "a.msh");
    ASSERT_TRUE(WriteInterfaceMesh(path, m, binary).ok());
    absl::StatusOr<ReadMesh> r = testing::ReadMshFile(path);
    ASSERT_TRUE(r.ok()) << r.status();
    ExpectSameMesh(m, *r, true);
    // Triangles are grouped by pair; match them as (sorted vertex triple -> pair name).
    std::map<std::array<int32_t, 3>, std::string> expected, found;
    for (size_t t = 0; t < m.num_triangles(); ++t) {
      expected[m.triangles[t]] = LabelPairName(m.labels[t]);
      ASSERT_EQ(r->cell_types[t], 2);
      const std::array<int32_t, 3> tri = {r->cells[t][0], r->cells[t][1], r->cells[t][2]};
      found[tri] = r->physical_names.at({2, r->physical[t]});
    }
    EXPECT_EQ(found, expected) << (binary ? "binary" : "ascii");
  }
}

TEST_F(SurfaceFiles, RegionSurfacesAreClosedInEveryFormat) {
  const InterfaceMesh m = MakeMesh();
  const std::vector<RegionSurface> regions = ExtractRegionSurfaces(m);
  for (const std::string fmt : {"stl", "obj", "ply", "off"}) {
    const std::string dir = Path("regions_" + fmt);
    absl::StatusOr<std::vector<std::string>> paths =
        WriteRegionSurfaces(dir, m, ParseRegionFormat(fmt).value());
    ASSERT_TRUE(paths.ok()) << paths.status();
    ASSERT_EQ(paths->size(), regions.size());
    for (size_t r = 0; r < regions.size(); ++r) {
      const std::string path = dir + "/region_" + std::to_string(regions[r].label) + "." + fmt;
      ASSERT_EQ((*paths)[r], path);
      absl::StatusOr<ReadMesh> read = fmt == "stl"   ? testing::ReadStlFile(path)
                                      : fmt == "obj" ? testing::ReadObjFile(path)
                                      : fmt == "ply" ? testing::ReadPlyFile(path)
                                                     : testing::ReadOffFile(path);
      ASSERT_TRUE(read.ok()) << read.status();
      std::vector<Triangle> tris;
      for (const auto& c : read->cells) tris.push_back({c[0], c[1], c[2]});
      EXPECT_EQ(testing::UnmatchedDirectedEdges(tris), 0) << path;
      EXPECT_EQ(tris.size(), regions[r].triangles.size()) << path;
      const double expected = EnclosedVolume(regions[r].positions, regions[r].triangles);
      EXPECT_NEAR(EnclosedVolume(read->points, tris), expected, 1e-5 * std::abs(expected)) << path;
      EXPECT_GT(expected, 0.0) << path;
    }
  }
}

TEST_F(SurfaceFiles, FailedWritesLeaveNothingBehind) {
  const InterfaceMesh m = MakeMesh();
  const absl::Status s = WriteInterfaceMesh(Path("missing_dir/s.vtu"), m);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("does not exist"), absl::string_view::npos) << s;
  EXPECT_FALSE(WriteInterfaceMesh(Path("s.xyz"), m).ok());
  EXPECT_TRUE(std::filesystem::is_empty(dir_));
}

TEST(ImageFiles, RoundTripEveryTypeAndFormat) {
  const std::string dir = testing::MakeTempDir("images");
  struct Case {
    LabelType type;
    std::vector<int32_t> labels;
  };
  for (const Case& c : {Case{LabelType::kUint8, {0, 7, 255}}, Case{LabelType::kUint16, {0, 300, 65535}},
                        Case{LabelType::kInt16, {-32768, -2, 4}},
                        Case{LabelType::kInt32, {-2000000000, 5, 2000000000}}}) {
    LabelVolume v = testing::RandomVolume({5, 4, 3}, c.labels, c.type, 2);
    VolumeGeometry g = v.geometry();
    g.spacing = {0.5, 0.25, 2.0};
    g.origin = {-1.0, 2.5, 10.0};
    LabelVolume w = LabelVolume::Create(g, c.type).value();
    std::memcpy(w.mutable_bytes().data(), v.bytes().data(), v.bytes().size());
    for (const std::string ext : {".nii.gz", ".nii", ".nrrd", ".mha"}) {
      const std::string path = dir + "/v_" + std::string(LabelTypeName(c.type)) + ext;
      ASSERT_TRUE(WriteLabelVolume(path, w).ok()) << path;
      absl::StatusOr<LabelVolume> r = ReadLabelVolume(path);
      ASSERT_TRUE(r.ok()) << r.status();
      EXPECT_EQ(r->type(), c.type) << path;
      EXPECT_EQ(r->geometry().dims, g.dims) << path;
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(r->geometry().spacing[a], g.spacing[a], 1e-6) << path;
        EXPECT_NEAR(r->geometry().origin[a], g.origin[a], 1e-5) << path;
      }
      ASSERT_EQ(r->bytes().size(), w.bytes().size());
      EXPECT_EQ(std::memcmp(r->bytes().data(), w.bytes().data(), w.bytes().size()), 0) << path;
    }
  }
}

// A MetaImage file written by hand, to make images the writer refuses to make.
void WriteMha(const std::string& path, const std::string& dims, const std::string& spacing,
              const std::string& type, const std::string& raw) {
  std::ofstream out(path, std::ios::binary);
  out << "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
      << "DimSize = " << dims << "\nElementSpacing = " << spacing << "\nOffset = 0 0 0\n"
      << "TransformMatrix = 1 0 0 0 1 0 0 0 1\nElementType = " << type
      << "\nElementDataFile = LOCAL\n"
      << raw;
}

TEST(ImageFiles, FloatImagesNeedWholeNumbers) {
  const std::string dir = testing::MakeTempDir("float_images");
  std::vector<float> values(2 * 2 * 2, 3.0f);
  values[5] = 700.0f;
  WriteMha(dir + "/whole.mha", "2 2 2", "1 1 1", "MET_FLOAT",
           std::string(reinterpret_cast<const char*>(values.data()), values.size() * 4));
  absl::StatusOr<LabelVolume> whole = ReadLabelVolume(dir + "/whole.mha");
  ASSERT_TRUE(whole.ok()) << whole.status();
  EXPECT_EQ(whole->type(), LabelType::kUint16);  // smallest type holding 3 and 700
  EXPECT_EQ(whole->Get(1, 0, 1), 700);
  values[5] = 2.5f;
  WriteMha(dir + "/fraction.mha", "2 2 2", "1 1 1", "MET_FLOAT",
           std::string(reinterpret_cast<const char*>(values.data()), values.size() * 4));
  absl::StatusOr<LabelVolume> fraction = ReadLabelVolume(dir + "/fraction.mha");
  ASSERT_FALSE(fraction.ok());
  EXPECT_NE(fraction.status().message().find("whole numbers"), absl::string_view::npos)
      << fraction.status();
  EXPECT_NE(fraction.status().message().find("(1, 0, 1)"), absl::string_view::npos)
      << fraction.status();
}

}  // namespace
}  // namespace mmt
