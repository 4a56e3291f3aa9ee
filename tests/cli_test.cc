// The mmt command line: bad input gives one clear line and no output file; good input gives
// the same bytes for any thread count.
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/test_support.h"

namespace mmt {
namespace {

namespace fs = std::filesystem;

struct CommandResult {
  int exit_code;
  std::string out, err;
};

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir(::testing::UnitTest::GetInstance()->current_test_info()->name());
  }

  CommandResult Mmt(const std::string& args) {
    const std::string out = dir_ + "/.stdout", err = dir_ + "/.stderr";
    const std::string cmd = std::string(MMT_BINARY) + " " + args + " >" + out + " 2>" + err;
    const int status = std::system(cmd.c_str());
    CommandResult r{WIFEXITED(status) ? WEXITSTATUS(status) : -1, testing::ReadFileBytes(out),
                    testing::ReadFileBytes(err)};
    fs::remove(out);
    fs::remove(err);
    return r;
  }

  // Fails unless the command failed with exactly one line on stderr mentioning `what`.
  void ExpectOneLineError(const std::string& args, const std::string& what) {
    const CommandResult r = Mmt(args);
    EXPECT_NE(r.exit_code, 0) << args;
    ASSERT_FALSE(r.err.empty()) << args;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << "stderr: " << r.err;
  }

  std::string P(const std::string& name) { return dir_ + "/" + name; }

  // Files in the test directory (no temporaries may be left).
  std::vector<std::string> Files() {
    std::vector<std::string> out;
    for (const auto& e : fs::recursive_directory_iterator(dir_)) out.push_back(e.path().filename());
    std::sort(out.begin(), out.end());
    return out;
  }

  void WriteMha(const std::string& name, const std::string& dims, const std::string& spacing,
                size_t voxels) {
    std::ofstream out(P(name), std::ios::binary);
    out << "ObjectType = Image\nNDims = 3\nBinaryData = True\nDimSize = " << dims
        << "\nElementSpacing = " << spacing
        << "\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n"
        << std::string(voxels, '\1');
  }

  std::string dir_;
};

TEST_F(Cli, MissingInput) {
  ExpectOneLineError("mesh " + P("nope.nii.gz") + " --surface " + P("s.vtu"), "no such file");
}

TEST_F(Cli, UnreadableFormat) {
  std::ofstream(P("junk.nii")) << "this is not a NIfTI file at all, just text";
  ExpectOneLineError("mesh " + P("junk.nii") + " --surface " + P("s.vtu"), "cannot read");
  std::ofstream(P("junk.txt")) << "text";
  ExpectOneLineError("mesh " + P("junk.txt") + " --surface " + P("s.vtu"), "unsupported format");
  EXPECT_FALSE(fs::exists(P("s.vtu")));
}

// A cut or changed input file ends with exit status 1 and one line naming the file and the
// bytes expected and found; no output appears.
TEST_F(Cli, DamagedInputFilesAreRefused) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 24 -q").exit_code, 0);
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii") + " --size 24 -q").exit_code, 0);
  const std::string gz = testing::ReadFileBytes(P("m.nii.gz")),
                    nii = testing::ReadFileBytes(P("m.nii"));
  auto refused = [&](const std::string& name, const std::string& bytes, const std::string& what) {
    std::ofstream(P(name), std::ios::binary) << bytes;
    const CommandResult r = Mmt("mesh " + P(name) + " --surface " + P("s.vtu"));
    EXPECT_EQ(r.exit_code, 1) << name << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(P(name)), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(P("s.vtu")));
  };
  refused("cut.nii.gz", gz.substr(0, gz.size() / 3), "bytes its header implies");
  refused("half.nii", nii.substr(0, nii.size() / 2), "the file holds");
  std::string flipped = gz;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x10);
  refused("flipped.nii.gz", flipped, "bytes");
  std::string trailer = gz;
  trailer[trailer.size() - 6] = static_cast<char>(trailer[trailer.size() - 6] ^ 0x01);  // CRC-32
  refused("crc.nii.gz", trailer, "CRC-32");
}

TEST_F(Cli, OneVoxelThickVolume) {
  WriteMha("flat.mha", "8 8 1", "1 1 1", 64);
  ExpectOneLineError("mesh " + P("flat.mha") + " --surface " + P("s.vtu"), "1 voxel thick");
  EXPECT_FALSE(fs::exists(P("s.vtu")));
}

TEST_F(Cli, BadSpacingInEveryFormat) {
  for (const std::string spacing : {"0 1 1", "-1 1 1", "nan 1 1", "1 inf 1"}) {
    WriteMha("bad.mha", "4 4 4", spacing, 64);
    ExpectOneLineError("mesh " + P("bad.mha") + " --surface " + P("s.vtu"), "spacing");
    std::ofstream nrrd(P("bad.nrrd"), std::ios::binary);
    nrrd << "NRRD0004\ntype: unsigned char\ndimension: 3\nsizes: 4 4 4\nspacings: " << spacing
         << "\nencoding: raw\n\n"
         << std::string(64, '\1');
    nrrd.close();
    ExpectOneLineError("mesh " + P("bad.nrrd") + " --surface " + P("s.vtu"), "spacing");
    EXPECT_FALSE(fs::exists(P("s.vtu"))) << spacing;
  }
  // NIfTI: patch pixdim[1] of a valid file (niftilib would silently turn 0 and NaN into 1).
  ASSERT_EQ(Mmt("phantom spheres " + P("ok.nii") + " --size 8").exit_code, 0);
  const std::string ok = testing::ReadFileBytes(P("ok.nii"));
  for (float v : {0.0f, -1.0f, std::nanf("")}) {
    std::string bad = ok;
    std::memcpy(bad.data() + 80, &v, 4);
    std::ofstream(P("bad.nii"), std::ios::binary) << bad;
    ExpectOneLineError("mesh " + P("bad.nii") + " --surface " + P("s.vtu"), "spacing along x");
    EXPECT_FALSE(fs::exists(P("s.vtu"))) << v;
  }
}

TEST_F(Cli, TooManyLabelsForTheOutputType) {
  ExpectOneLineError("phantom random " + P("r.nii.gz") + " --labels 70000", "do not fit");
  EXPECT_FALSE(fs::exists(P("r.nii.gz")));
}

TEST_F(Cli, UnwritableOrUnknownOutput) {
  ASSERT_EQ(Mmt("phantom spheres " + P("s.nii.gz") + " --size 12").exit_code, 0);
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --surface " + P("no/such/dir/s.vtu"),
                     "does not exist");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --surface " + P("s.xyz"), "unknown format");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --surface /proc/mmt_test.vtu", "cannot write");
  ExpectOneLineError("mesh " + P("s.nii.gz"), "nothing to write");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --surface " + P("a.vtu") + " --region-surfaces " +
                         P("r") + " --region-format xyz",
                     "region surface format");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --surface " + P("a.vtu") + " --downsample 20",
                     "fewer than 2 voxels");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --surface " + P("a.vtu") + " --crop 0:4,0:4,5:5",
                     "crop range");
  EXPECT_EQ(Files(), std::vector<std::string>{"s.nii.gz"});
}

TEST_F(Cli, OutputsAreIdenticalForAnyThreadCount) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 48").exit_code, 0);
  for (const std::string ext : {"vtu", "vtk", "ply", "msh"}) {
    std::string first;
    for (int threads : {1, 2, 7}) {
      const std::string out = P(absl::StrCat("m", threads, ".", ext));
      const CommandResult r = Mmt("mesh " + P("m.nii.gz") + " -q --threads " +
                                  std::to_string(threads) + " --surface " + out);
      ASSERT_EQ(r.exit_code, 0) << r.err;
      const std::string bytes = testing::ReadFileBytes(out);
      ASSERT_GT(bytes.size(), 1000u);
      if (first.empty()) {
        first = bytes;
      } else {
        EXPECT_TRUE(bytes == first) << ext << " differs at " << threads << " threads";
      }
    }
  }
}

TEST_F(Cli, ReportDescribesInputSurfaceAndTimings) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 32").exit_code, 0);
  const CommandResult r =
      Mmt("mesh " + P("m.nii.gz") + " --surface " + P("m.vtu") + " --region-surfaces " +
          P("regions") + " --region-format off --report " + P("r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("triangles"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(testing::ReadFileBytes(P("r.json")));
  EXPECT_EQ(j["input"]["dims"], nlohmann::json::array({32, 24, 32}));
  EXPECT_EQ(j["input"]["label_type"], "uint8");
  EXPECT_EQ(j["input"]["labels"].size(), 9u);  // air + 8 tissues
  int64_t voxels = 0;
  for (const auto& l : j["input"]["labels"]) voxels += l["voxels"].get<int64_t>();
  EXPECT_EQ(voxels, 32 * 24 * 32);
  EXPECT_GT(j["surface"]["triangles"].get<int64_t>(), 0);
  EXPECT_EQ(j["surface"]["regions"].size(), 9u);
  for (const auto& region : j["surface"]["regions"]) {
    EXPECT_EQ(region["open_edges"], 0);
    EXPECT_EQ(region["nonmanifold_edges"], 0);
    EXPECT_GT(region["volume_mm3"].get<double>(), 0.0);
    EXPECT_TRUE(
        fs::exists(P("regions/region_" + std::to_string(region["label"].get<int>()) + ".off")));
  }
  for (const char* t : {"read_s", "extract_s", "write_s", "total_s"}) {
    ASSERT_TRUE(j["timings"].contains(t)) << t;
    EXPECT_GE(j["timings"][t].get<double>(), 0.0);
  }
}

TEST_F(Cli, VolumeOptionsAreChecked) {
  ASSERT_EQ(Mmt("phantom spheres " + P("s.nii.gz") + " --size 12").exit_code, 0);
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --volume mmc:" + P("m"), "--pure-tets");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --volume " + P("v.node"), "--pure-tets");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --surface " + P("a.vtu") + " --pure-tets",
                     "--volume");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --volume " + P("v.xyz"), "unknown format");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --volume " + P("v.vtu") + " --exclude 1,x",
                     "--exclude");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --volume " + P("nodir/v.vtu"), "does not exist");
  EXPECT_EQ(Files(), std::vector<std::string>{"s.nii.gz"});
}

TEST_F(Cli, VolumeFilesAreIdenticalForAnyThreadCount) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 32").exit_code, 0);
  struct Out {
    std::string arg;
    std::vector<std::string> files;
    bool pure;
  };
  for (const Out& o :
       {Out{"v.vtu", {"v.vtu"}, false}, Out{"v.msh", {"v.msh"}, false},
        Out{"v.mesh", {"v.mesh"}, false}, Out{"t.ele", {"t.node", "t.ele", "t.face"}, true},
        Out{"mmc:k", {"node_k.dat", "elem_k.dat"}, true}}) {
    std::vector<std::string> first;
    for (int threads : {1, 2, 7}) {
      const std::string arg = o.arg.rfind("mmc:", 0) == 0 ? "mmc:" + P(o.arg.substr(4)) : P(o.arg);
      const CommandResult r = Mmt(absl::StrCat("mesh ", P("m.nii.gz"), " -q --threads ", threads,
                                               " --volume ", arg, o.pure ? " --pure-tets" : ""));
      ASSERT_EQ(r.exit_code, 0) << r.err;
      for (size_t f = 0; f < o.files.size(); ++f) {
        const std::string bytes = testing::ReadFileBytes(P(o.files[f]));
        ASSERT_GT(bytes.size(), 100u) << o.files[f];
        if (threads == 1) {
          first.push_back(bytes);
        } else {
          EXPECT_TRUE(bytes == first[f]) << o.files[f] << " differs at " << threads << " threads";
        }
      }
    }
  }
}

TEST_F(Cli, ReportDescribesTheVolume) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 32").exit_code, 0);
  const CommandResult r = Mmt("mesh " + P("m.nii.gz") + " --surface " + P("s.vtu") + " --volume " +
                              P("v.vtu") + " --report " + P("r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(testing::ReadFileBytes(P("r.json")));
  const auto& v = j["volume"];
  const int64_t elements = v["elements"].get<int64_t>();
  EXPECT_GT(elements, 0);
  EXPECT_EQ(v["elements_by_type"]["tetrahedra"].get<int64_t>() +
                v["elements_by_type"]["pyramids"].get<int64_t>() +
                v["elements_by_type"]["prisms"].get<int64_t>(),
            elements);
  EXPECT_EQ(v["excluded_labels"], nlohmann::json::array({0}));
  EXPECT_EQ(v["regions"].size(), 8u);  // every tissue, no air
  // Each region's volume equals what its surface encloses.
  for (const auto& region : v["regions"]) {
    for (const auto& s : j["surface"]["regions"]) {
      if (s["label"] == region["label"]) {
        EXPECT_NEAR(region["volume_mm3"].get<double>(), s["volume_mm3"].get<double>(),
                    1e-9 * s["volume_mm3"].get<double>());
      }
    }
  }
  EXPECT_GT(v["min_dihedral_deg"].get<double>(), 9.0);
  EXPECT_LT(v["max_dihedral_deg"].get<double>(), 161.0);
  EXPECT_EQ(v["worst_element"]["location"].size(), 3u);
  EXPECT_TRUE(j["timings"].contains("volume_s"));
}

TEST_F(Cli, SmoothingAndSimplificationOptionsAreChecked) {
  ASSERT_EQ(Mmt("phantom spheres " + P("s.nii.gz") + " --size 12").exit_code, 0);
  const std::string base = "mesh " + P("s.nii.gz") + " --surface " + P("a.vtu") + " ";
  ExpectOneLineError(base + "--smooth -1", "--smooth");
  ExpectOneLineError(base + "--smooth 2 --smooth-method wiggle", "sinc, taubin or laplacian");
  ExpectOneLineError(base + "--smooth 2 --pass-band -1", "--pass-band");
  ExpectOneLineError(base + "--smooth 2 --pass-band 2", "--pass-band");
  ExpectOneLineError(base + "--smooth 2 --pass-band nan", "--pass-band");
  ExpectOneLineError(base + "--smooth 2 --max-move nan", "--max-move");
  ExpectOneLineError(base + "--smooth 2 --lambda 0", "--lambda");
  ExpectOneLineError(base + "--smooth 2 --lambda nan", "--lambda");
  ExpectOneLineError(base + "--smooth 2 --mu 0.2", "--mu");
  ExpectOneLineError(base + "--simplify 0", "--simplify");
  ExpectOneLineError(base + "--simplify 1.5", "--simplify");
  ExpectOneLineError(base + "--simplify 0.5,abc", "--simplify");
  ExpectOneLineError(base + "--simplify 0.5,0.5", "repeats");
  ExpectOneLineError(base + "--simplify 0t", "--simplify");
  ExpectOneLineError(base + "--simplify 12.5t", "--simplify");
  ExpectOneLineError(base + "--simplify 300t,0.5,300t", "repeats");
  ExpectOneLineError(base + "--simplify 300t --target-triangles 300", "repeats");
  ExpectOneLineError(base + "--target-triangles -3", "--target-triangles");
  ExpectOneLineError(base + "--smooth-after 3 --target-triangles 0", "--simplify");
  ExpectOneLineError(base + "--simplify 0.5 --max-error -1", "--max-error");
  ExpectOneLineError(base + "--simplify 0.5 --max-distance -1", "--max-distance");
  ExpectOneLineError(base + "--simplify 0.5 --min-angle 70", "--min-angle");
  ExpectOneLineError(base + "--smooth-after 3", "--simplify");
  ExpectOneLineError("mesh " + P("s.nii.gz") + " --volume " + P("v.vtu") + " --simplify 0.5",
                     "apply to surfaces");
  EXPECT_EQ(Files(), std::vector<std::string>{"s.nii.gz"});
}

TEST_F(Cli, LevelsOfDetailFromOneRun) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 40").exit_code, 0);
  ASSERT_EQ(
      Mmt("mesh " + P("m.nii.gz") + " -q --surface " + P("raw.vtu") + " --report " + P("raw.json"))
          .exit_code,
      0);
  const CommandResult r =
      Mmt("mesh " + P("m.nii.gz") + " --surface " + P("s.vtu") + " --region-surfaces " +
          P("regions") + " --smooth 3 --simplify 0.5,0.2 --smooth-after 2 --report " + P("r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f :
       {"s_0.5.vtu", "s_0.2.vtu", "regions_0.5/region_1.stl", "regions_0.2/region_8.stl"}) {
    EXPECT_TRUE(fs::exists(P(f))) << f;
  }
  EXPECT_FALSE(fs::exists(P("s.vtu")));
  const nlohmann::json raw = nlohmann::json::parse(testing::ReadFileBytes(P("raw.json")));
  const nlohmann::json j = nlohmann::json::parse(testing::ReadFileBytes(P("r.json")));
  const int64_t triangles = raw["surface"]["triangles"].get<int64_t>();
  ASSERT_EQ(j["simplified"].size(), 2u);
  for (const auto& level : j["simplified"]) {
    const double f = level["fraction"].get<double>();
    EXPECT_LE(level["triangles"].get<int64_t>(), std::llround(f * triangles) + 1);
    EXPECT_GE(level["triangles"].get<int64_t>(), std::llround(0.9 * f * triangles));
    EXPECT_EQ(level["file"].get<std::string>(), P(f == 0.5 ? "s_0.5.vtu" : "s_0.2.vtu"));
    for (const auto& region : level["regions"]) {
      EXPECT_EQ(region["open_edges"].get<int64_t>(), 0);
      EXPECT_EQ(region["nonmanifold_edges"].get<int64_t>(), 0);
    }
  }
  EXPECT_GT(j["timings"]["smooth_s"].get<double>(), 0.0);
  EXPECT_GT(j["timings"]["simplify_s"].get<double>(), 0.0);
  EXPECT_TRUE(j.contains("smoothing_limited_moves"));
}

TEST_F(Cli, LevelsByTriangleCountMixWithFractions) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 40").exit_code, 0);
  const CommandResult r =
      Mmt("mesh " + P("m.nii.gz") + " --surface " + P("s.vtu") +
          " --simplify 10000t,0.5 --target-triangles 5000 --report " + P("r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("smallest angle"), std::string::npos) << r.out;
  const nlohmann::json j = nlohmann::json::parse(testing::ReadFileBytes(P("r.json")));
  ASSERT_EQ(j["simplified"].size(), 3u);
  // Fractions first, then counts, each in the order given.
  const auto& half = j["simplified"][0];
  EXPECT_EQ(half["fraction"].get<double>(), 0.5);
  EXPECT_TRUE(half["target_triangles"].is_null());
  EXPECT_EQ(half["file"].get<std::string>(), P("s_0.5.vtu"));
  const int64_t counts[2] = {10000, 5000};
  for (int i = 0; i < 2; ++i) {
    const auto& level = j["simplified"][i + 1];
    EXPECT_EQ(level["target_triangles"].get<int64_t>(), counts[i]);
    EXPECT_LE(level["triangles"].get<int64_t>(), counts[i]);
    EXPECT_GE(level["triangles"].get<int64_t>(), counts[i] * 9 / 10);
    EXPECT_EQ(level["file"].get<std::string>(), P(absl::StrCat("s_", counts[i], "t.vtu")));
    EXPECT_TRUE(fs::exists(P(absl::StrCat("s_", counts[i], "t.vtu"))));
  }
  for (const auto& level : j["simplified"]) {
    const auto& shape = level["triangle_shape"];
    const double lo = shape["min_angle_deg"].get<double>(),
                 p1 = shape["min_angle_p1_deg"].get<double>(),
                 p5 = shape["min_angle_p5_deg"].get<double>(),
                 mid = shape["min_angle_median_deg"].get<double>();
    EXPECT_GT(lo, 0.0);
    EXPECT_LE(lo, p1);
    EXPECT_LE(p1, p5);
    EXPECT_LE(p5, mid);
    EXPECT_LE(mid, 60.0);
    EXPECT_GE(shape["max_angle_deg"].get<double>(), 60.0);
    EXPECT_LT(shape["max_angle_deg"].get<double>(), 180.0);
  }
}

TEST_F(Cli, SmoothedAndSimplifiedFilesAreIdenticalForAnyThreadCount) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 36").exit_code, 0);
  std::string first_surface, first_volume;
  for (int threads : {1, 2, 7}) {
    const CommandResult r = Mmt(absl::StrCat("mesh ", P("m.nii.gz"), " -q --threads ", threads,
                                             " --surface ", P("s.vtu"), " --volume ", P("v.vtu"),
                                             " --smooth 4 --simplify 0.3 --smooth-after 2"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string surface = testing::ReadFileBytes(P("s.vtu"));
    const std::string volume = testing::ReadFileBytes(P("v.vtu"));
    ASSERT_GT(surface.size(), 1000u);
    if (threads == 1) {
      first_surface = surface;
      first_volume = volume;
    } else {
      EXPECT_TRUE(surface == first_surface) << threads << " threads";
      EXPECT_TRUE(volume == first_volume) << threads << " threads";
    }
  }
}

TEST_F(Cli, FeOptionsAreChecked) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 24").exit_code, 0);
  ExpectOneLineError("mesh " + P("m.nii.gz") + " --fe-volume " + P("fe.vtu") + " --fe-quality 0.5",
                     "--fe-quality");
  ExpectOneLineError("mesh " + P("m.nii.gz") + " --surface " + P("s.vtu") + " --fe-max-edge 2",
                     "--fe-volume");
  ExpectOneLineError("mesh " + P("m.nii.gz") + " --fe-volume " + P("fe.xyz"), "fe.xyz");
  ExpectOneLineError("mesh " + P("m.nii.gz") + " --fe-volume " + P("fe.vtu") + " --fe-max-edge -1",
                     "--fe-max-edge");
  EXPECT_EQ(Files(), std::vector<std::string>{"m.nii.gz"});
}

// One FE mesh per level, named like the levels; region volumes as the levels' surfaces enclose;
// the same bytes for any thread count.
TEST_F(Cli, FeMeshPerLevel) {
  ASSERT_EQ(Mmt("phantom mouse " + P("m.nii.gz") + " --size 32").exit_code, 0);
  for (const char* threads : {"1", "2"}) {
    const std::string dir = P(threads);
    fs::create_directories(dir);
    const CommandResult r = Mmt("mesh " + P("m.nii.gz") + " -q --smooth 3 --simplify 0.5,0.2 --fe-volume " +
                                dir + "/fe.vtu --report " + dir + "/r.json --threads " + threads);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  for (const char* f : {"fe_0.5.vtu", "fe_0.2.vtu"}) {
    ASSERT_TRUE(fs::exists(P(std::string("1/") + f))) << f;
    EXPECT_EQ(testing::ReadFileBytes(P(std::string("1/") + f)), testing::ReadFileBytes(P(std::string("2/") + f)))
        << f;
  }
  EXPECT_FALSE(fs::exists(P("1/fe.vtu")));
  const nlohmann::json j = nlohmann::json::parse(testing::ReadFileBytes(P("2/r.json")));
  ASSERT_EQ(j["fe_volumes"].size(), 2u);
  ASSERT_EQ(j["simplified"].size(), 2u);
  for (size_t l = 0; l < 2; ++l) {
    const nlohmann::json& fe = j["fe_volumes"][l];
    const nlohmann::json& level = j["simplified"][l];
    EXPECT_EQ(fe["fraction"], level["fraction"]);
    EXPECT_EQ(fe["file"].get<std::string>(), P(l == 0 ? "2/fe_0.5.vtu" : "2/fe_0.2.vtu"));
    EXPECT_GT(fe["elements"].get<int64_t>(), 0);
    EXPECT_GT(fe["min_dihedral_deg"].get<double>(), 0.0);
    EXPECT_LE(fe["min_dihedral_deg"].get<double>(), fe["min_dihedral_p1_deg"].get<double>());
    EXPECT_TRUE(fe["worst_element"].is_object());
    // Every region but air (excluded), with the volume its simplified surface encloses.
    for (const auto& region : level["regions"]) {
      const int label = region["label"].get<int>();
      bool found = false;
      for (const auto& fr : fe["regions"]) {
        if (fr["label"].get<int>() != label) continue;
        found = true;
        const double v = region["volume_mm3"].get<double>();
        EXPECT_NEAR(fr["volume_mm3"].get<double>(), v, 1e-9 * std::abs(v)) << label;
      }
      EXPECT_EQ(found, label != 0) << label;
    }
  }
  EXPECT_GT(j["timings"]["fe_s"].get<double>(), 0.0);
}

}  // namespace
}  // namespace mmt
