// Every volume format read back by an independent reader: the same vertices, cells, regions and
// faces, each cell positively oriented in the format's own convention.
#include <filesystem>
#include <map>
#include <set>

#include "core/execution_context.h"
#include "core/io/surface_writers.h"
#include "core/io/volume_writers.h"
#include "core/mesh_pipeline.h"
#include "gtest/gtest.h"
#include "tests/mesh_readers.h"
#include "tests/test_support.h"
#include "tests/volume_support.h"

namespace mmt {
namespace {

using testing::ReadMesh;

VolumeMesh Make(bool pure) {
  const LabelVolume v = testing::RandomVolume({10, 9, 8}, {0, 1, 2, 7}, LabelType::kUint8, 6);
  MeshOptions o;
  o.volume = true;
  o.pure_tets = pure;
  ExecutionContext context;
  return MeshVolume(v, o, context).value().volume;
}

// Cells as (sorted vertex ids -> label), and the same for faces with pair names.
using Cells = std::map<std::vector<int32_t>, int32_t>;
Cells CellsOf(const VolumeMesh& m) {
  Cells out;
  auto add = [&](const int32_t* v, int n, int32_t label) {
    std::vector<int32_t> key(v, v + n);
    std::sort(key.begin(), key.end());
    out[key] = label;
  };
  for (size_t c = 0; c < m.tets.size(); ++c) add(m.tets[c].data(), 4, m.tet_regions[c]);
  for (size_t c = 0; c < m.pyramids.size(); ++c) add(m.pyramids[c].data(), 5, m.pyramid_regions[c]);
  for (size_t c = 0; c < m.prisms.size(); ++c) add(m.prisms[c].data(), 6, m.prism_regions[c]);
  return out;
}

// 6 x volume in this library's convention, after converting a file's cell to it.
double Volume6(const std::vector<Vec3>& p, const std::vector<int32_t>& c) {
  auto t = [&](int a, int b, int d, int e) { return testing::Tet6(p[c[a]], p[c[b]], p[c[d]], p[c[e]]); };
  if (c.size() == 4) return t(0, 1, 2, 3);
  if (c.size() == 5) return std::min(t(0, 1, 2, 4), t(0, 2, 3, 4));
  return std::min({t(0, 1, 2, 3), t(1, 2, 3, 4), t(2, 3, 4, 5)});
}

void ExpectCells(const VolumeMesh& m, const ReadMesh& r, const std::vector<int32_t>& labels,
                 bool vtk_wedges, const std::string& what) {
  ASSERT_EQ(r.points.size(), m.num_vertices()) << what;
  for (size_t v = 0; v < m.num_vertices(); ++v) ASSERT_EQ(r.points[v], m.positions[v]) << what;
  Cells read;
  for (size_t c = 0; c < r.cells.size(); ++c) {
    std::vector<int32_t> cell = r.cells[c];
    if (cell.size() == 6 && vtk_wedges) cell = {cell[0], cell[2], cell[1], cell[3], cell[5], cell[4]};
    EXPECT_GT(Volume6(r.points, cell), 0.0) << what << ": cell " << c << " not positive";
    std::vector<int32_t> key = cell;
    std::sort(key.begin(), key.end());
    read[key] = labels[c];
  }
  EXPECT_EQ(read, CellsOf(m)) << what;
}

class VolumeFiles : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("volume_io"); }
  std::string P(const std::string& name) { return dir_ + "/" + name; }
  std::string dir_;
};

TEST_F(VolumeFiles, VtuCellsRegionsAndVtkWedgeOrder) {
  for (bool pure : {false, true}) {
    const VolumeMesh m = Make(pure);
    ASSERT_TRUE(WriteVolumeMesh(P("v.vtu"), m).ok());
    const ReadMesh r = testing::ReadVtuFile(P("v.vtu")).value();
    for (size_t c = 0; c < r.cells.size(); ++c) {
      const int expected = r.cells[c].size() == 4 ? 10 : r.cells[c].size() == 5 ? 14 : 13;
      ASSERT_EQ(r.cell_types[c], expected);
    }
    ExpectCells(m, r, r.cell_data.at("region"), true, pure ? "vtu pure" : "vtu mixed");
    if (!pure) {
      EXPECT_FALSE(m.prisms.empty());
    }
  }
}

TEST_F(VolumeFiles, MshPhysicalVolumesAndSurfaces) {
  for (bool binary : {false, true}) {
    const VolumeMesh m = Make(false);
    ASSERT_TRUE(WriteVolumeMesh(P("v.msh"), m, binary).ok());
    const ReadMesh r = testing::ReadMshFile(P("v.msh")).value();
    ReadMesh cells = r, faces = r;
    cells.cells.clear();
    faces.cells.clear();
    std::vector<int32_t> labels;
    std::map<std::vector<int32_t>, std::string> face_names;
    for (size_t c = 0; c < r.cells.size(); ++c) {
      const int type = r.cell_types[c];
      if (type == 2 || type == 3) {
        std::vector<int32_t> key = r.cells[c];
        std::sort(key.begin(), key.end());
        face_names[key] = r.physical_names.at({2, r.physical[c]});
        continue;
      }
      const std::string name = r.physical_names.at({3, r.physical[c]});
      ASSERT_EQ(name.rfind("region_", 0), 0u) << name;
      labels.push_back(std::stoi(name.substr(7)));
      cells.cells.push_back(r.cells[c]);
      if (std::stoi(name.substr(7)) >= 1) {
        EXPECT_EQ(r.physical[c], labels.back());  // tag = label
      }
    }
    ExpectCells(m, cells, labels, false, binary ? "msh binary" : "msh ascii");
    std::map<std::vector<int32_t>, std::string> expected;
    for (size_t f = 0; f < m.face_triangles.size(); ++f) {
      std::vector<int32_t> key(m.face_triangles[f].begin(), m.face_triangles[f].end());
      std::sort(key.begin(), key.end());
      expected[key] = LabelPairName(m.face_triangle_labels[f]);
    }
    for (size_t f = 0; f < m.face_quads.size(); ++f) {
      std::vector<int32_t> key(m.face_quads[f].begin(), m.face_quads[f].end());
      std::sort(key.begin(), key.end());
      expected[key] = LabelPairName(m.face_quad_labels[f]);
    }
    EXPECT_EQ(face_names, expected);
    EXPECT_FALSE(m.face_quads.empty());
  }
}

TEST_F(VolumeFiles, MeditCellsReferencedByLabel) {
  const VolumeMesh m = Make(false);
  ASSERT_TRUE(WriteVolumeMesh(P("v.mesh"), m).ok());
  const ReadMesh r = testing::ReadMeditFile(P("v.mesh")).value();
  ReadMesh cells = r;
  cells.cells.clear();
  std::vector<int32_t> labels;
  size_t faces = 0;
  for (size_t c = 0; c < r.cells.size(); ++c) {
    if (r.cell_types[c] == 3 || r.cell_types[c] == 40) {
      ++faces;
      continue;
    }
    cells.cells.push_back(r.cells[c]);
    labels.push_back(r.cell_data.at("ref")[c]);
  }
  ExpectCells(m, cells, labels, false, "medit");
  EXPECT_EQ(faces, m.face_triangles.size() + m.face_quads.size());
}

TEST_F(VolumeFiles, TetGenAndMmcNeedTetrahedra) {
  const VolumeMesh mixed = Make(false);
  const absl::Status refused = WriteVolumeMesh(P("t.node"), mixed);
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("--pure-tets"), absl::string_view::npos);
  EXPECT_FALSE(WriteVolumeMesh("mmc:" + P("x"), mixed).ok());
  EXPECT_TRUE(std::filesystem::is_empty(dir_)) << "a refused write left files";

  const VolumeMesh m = Make(true);
  ASSERT_TRUE(WriteVolumeMesh(P("t.ele"), m).ok());
  const ReadMesh t = testing::ReadTetGenFiles(P("t.node"), P("t.ele")).value();
  ExpectCells(m, t, t.cell_data.at("ref"), false, "tetgen");
  EXPECT_EQ(testing::ReadTetGenFaces(P("t.face")).value().cells.size(), m.face_triangles.size());

  ASSERT_TRUE(WriteVolumeMesh("mmc:" + P("mouse"), m).ok());
  const ReadMesh c = testing::ReadMmcFiles(P("node_mouse.dat"), P("elem_mouse.dat")).value();
  ExpectCells(m, c, c.cell_data.at("ref"), false, "mmc");
}

}  // namespace
}  // namespace mmt
