// Scale-out: one volume split among three servers on loopback, each meshing a z-piece, joined
// by grid point: the same files as one server (and a local run) byte for byte, smoothing and
// simplification after joining; a failing server fails the run by name; servers check pieces.
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <sstream>
#include <thread>

#include "client/remote_mesh.h"
#include "client/scale_out.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "gtest/gtest.h"
#include "mmt/v1/mesh_service.grpc.pb.h"
#include "proto/request_messages.h"
#include "server/mesh_server.h"
#include "spdlog/sinks/ostream_sink.h"
#include "spdlog/spdlog.h"
#include "tests/call_support.h"
#include "tests/piece_support.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

// A server on a loopback port whose log goes to `log`.
std::unique_ptr<MeshServer> StartServer(std::ostringstream* log, CallLimits limits = {}) {
  ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.workers = 1;
  o.max_queue = 4;
  o.job_threads = 1;
  o.limits = limits;
  o.log = std::make_shared<spdlog::logger>("scale-out", std::make_shared<spdlog::sinks::ostream_sink_mt>(*log));
  absl::StatusOr<std::unique_ptr<MeshServer>> s = MeshServer::Start(o);
  EXPECT_TRUE(s.ok()) << s.status();
  return std::move(s).value();
}

int Mmt(const std::string& args, const std::string& err = "/dev/null") {
  return std::system((std::string(MMT_BINARY) + " " + args + " -q 2>" + err).c_str());
}

class ScaleOut : public ::testing::Test {
 protected:
  void SetUp() override {
    for (int i = 0; i < 3; ++i) {
      servers_.push_back(StartServer(&logs_[i]));
      addresses_.push_back("127.0.0.1:" + std::to_string(servers_.back()->port()));
    }
  }
  std::string AllServers() const { return addresses_[0] + "," + addresses_[1] + "," + addresses_[2]; }
  std::ostringstream logs_[3];
  std::vector<std::unique_ptr<MeshServer>> servers_;
  std::vector<std::string> addresses_;
};

TEST_F(ScaleOut, ThreeServersWriteTheFilesOfOneByteForByte) {
  const std::string dir = testing::MakeTempDir("scale_out_cli");
  const std::string input = dir + "/m.nii.gz";
  ASSERT_EQ(Mmt("phantom mouse " + input + " --size 40"), 0);
  for (const std::string& options :
       {std::string(" --volume VOL.msh"), std::string(" --volume VOL.vtu --pure-tets"),
        std::string(" --volume VOL.msh --smooth 3 --simplify 0.5,0.25 --smooth-after 1"),
        std::string(" --volume VOL.vtu --crop 3:37,:,5: --downsample 2 --exclude none")}) {
    for (const char* where : {"one", "three", "local"}) {
      const std::string out = dir + "/" + where;
      std::string o = options;
      o.replace(o.find("VOL"), 3, out + "_v");
      const std::string server = std::string(where) == "one"     ? " --server " + addresses_[0]
                                 : std::string(where) == "three" ? " --server " + AllServers()
                                                                 : "";
      ASSERT_EQ(Mmt("mesh " + input + " --surface " + out + ".vtu --region-surfaces " + out +
                    "_regions --report " + out + ".json" + o + server),
                0)
          << where << options;
    }
    const std::string volume_ext = options.find(".msh") != std::string::npos ? "_v.msh" : "_v.vtu";
    const bool levels = options.find("--simplify") != std::string::npos;
    std::vector<std::string> files = {volume_ext};
    if (levels) {
      files.insert(files.end(), {"_0.5.vtu", "_0.25.vtu", "_regions_0.5/region_5.stl"});
    } else {
      files.insert(files.end(), {".vtu", "_regions/region_5.stl", "_regions/region_1.stl"});
    }
    for (const std::string& f : files) {
      const std::string one = testing::ReadFileBytes(dir + "/one" + f);
      EXPECT_FALSE(one.empty()) << f << options;
      EXPECT_TRUE(one == testing::ReadFileBytes(dir + "/three" + f)) << f << options;
      EXPECT_TRUE(one == testing::ReadFileBytes(dir + "/local" + f)) << f << options;
    }
    // The reports agree but for timings and the files' names.
    auto measures = [&dir](const char* where) {
      std::string j = testing::ReadFileBytes(dir + "/" + where + ".json");
      j = j.substr(0, j.find("\"timings\""));
      const std::string name = dir + "/" + where;
      for (size_t at; (at = j.find(name)) != std::string::npos;) j.replace(at, name.size(), "OUT");
      return j;
    };
    EXPECT_FALSE(measures("local").empty());
    EXPECT_TRUE(measures("three") == measures("local")) << options;
  }
  // Every server meshed one piece of each run (after the single-server runs on the first).
  for (int i = 0; i < 3; ++i) {
    const std::string log = logs_[i].str();
    size_t pieces = 0;
    for (size_t at = 0; (at = log.find("(piece: slices", at)) != std::string::npos; ++at) ++pieces;
    EXPECT_EQ(pieces, 4u) << log;
  }
}

// Through the library, on volumes the phantom does not make: signed labels with the outside
// label's neighbour, a mirrored direction, fewer cube layers than servers; plain and compact.
TEST_F(ScaleOut, AwkwardVolumesStitchToTheLocalMeshes) {
  std::vector<LabelVolume> volumes;
  volumes.push_back(testing::RandomVolume({9, 8, 3}, {0, 1, 2, 3}, LabelType::kUint16, 7));  // 2 layers
  volumes.push_back(testing::RandomVolume({6, 7, 4}, {0, 5}, LabelType::kUint8, 8));          // 3 layers
  VolumeGeometry g;
  g.dims = {14, 12, 16};
  g.spacing = {0.2, 0.3, 0.45};
  g.origin = {10, -4, 2};
  g.direction = {0, 1, 0, 1, 0, 0, 0, 0, 1};  // mirrored
  volumes.push_back(testing::MakeVolume(g, LabelType::kInt32, [](int64_t i, int64_t j, int64_t k) {
    return (i - 7) * (i - 7) + (j - 6) * (j - 6) + (k - 8) * (k - 8) < 30 ? -2 : (i * j + k) % 5 == 0 ? 70000 : 0;
  }));
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (auto& s : servers_) channels.push_back(s->InProcessChannel());
  for (const LabelVolume& v : volumes) {
    for (bool pure_tets : {false, true}) {
      MeshJobOptions job;
      job.mesh.threads = 1;
      job.mesh.volume = true;
      job.mesh.pure_tets = pure_tets;
      ExecutionContext context;
      const MeshResult local = MeshVolume(v, job.mesh, context).value();
      for (v1::MeshEncoding encoding : {v1::MESH_ENCODING_PLAIN, v1::MESH_ENCODING_COMPACT}) {
        RemoteOptions o;
        o.retries = 0;
        o.chunk_bytes = 64 << 10;
        o.slab_bytes = 1;  // a slice per message
        o.mesh_encoding = encoding;
        absl::StatusOr<RemoteMeshes> split =
            MeshAcrossServers(v, job, o, addresses_, nullptr, nullptr, channels);
        ASSERT_TRUE(split.ok()) << split.status();
        EXPECT_EQ(split->mesh_encoding, encoding);
        EXPECT_EQ(testing::FirstDifference(split->result, local), "") << encoding;
        const VolumeMesh& a = split->result.volume;
        EXPECT_GT(a.num_cells(), 0u);
      }
    }
  }
}

TEST_F(ScaleOut, AFailingServerFailsTheRunByNameAndWritesNothing) {
  const std::string dir = testing::MakeTempDir("scale_out_failure");
  const std::string input = dir + "/m.nii.gz";
  ASSERT_EQ(Mmt("phantom mouse " + input + " --size 32"), 0);
  const std::string err = dir + "/err.txt";
  const std::string servers = addresses_[0] + ",127.0.0.1:1," + addresses_[2];
  EXPECT_NE(Mmt("mesh " + input + " --surface " + dir + "/x.vtu --volume " + dir + "/x.msh --retries 0 --server " + servers, err), 0);
  const std::string message = testing::ReadFileBytes(err);
  EXPECT_EQ(std::count(message.begin(), message.end(), '\n'), 1) << message;
  EXPECT_NE(message.find("piece 2 of 3"), std::string::npos) << message;
  EXPECT_NE(message.find("127.0.0.1:1"), std::string::npos) << message;
  EXPECT_NE(message.find("UNAVAILABLE"), std::string::npos) << message;
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.vtu"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.msh"));
  // Flags: a list entry without a port, --scale-out with a list.
  EXPECT_NE(Mmt("mesh " + input + " --surface " + dir + "/x.vtu --server " + addresses_[0] + ",nowhere", err), 0);
  EXPECT_NE(testing::ReadFileBytes(err).find("HOST:PORT"), std::string::npos);
  EXPECT_NE(Mmt("mesh " + input + " --surface " + dir + "/x.vtu --scale-out --server " + AllServers(), err), 0);
  EXPECT_NE(testing::ReadFileBytes(err).find("--scale-out"), std::string::npos);
}

TEST_F(ScaleOut, ScaleOutOverOneNameUsesItsAddresses) {
  absl::StatusOr<std::vector<std::string>> v4 = ResolveServers("127.0.0.1:5000");
  ASSERT_TRUE(v4.ok()) << v4.status();
  EXPECT_EQ(*v4, std::vector<std::string>{"ipv4:127.0.0.1:5000"});
  absl::StatusOr<std::vector<std::string>> v6 = ResolveServers("[::1]:7");
  ASSERT_TRUE(v6.ok()) << v6.status();
  EXPECT_EQ(*v6, std::vector<std::string>{"ipv6:[::1]:7"});
  EXPECT_EQ(ResolveServers("no-port").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ResolveServers(":5").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(HostOfTarget("dns:///mmt.lab.svc:50051"), "mmt.lab.svc");
  EXPECT_EQ(HostOfTarget("[fd00::7]:50051"), "fd00::7");
  EXPECT_EQ(ResolveServers("no-such-host.invalid:5").status().code(), absl::StatusCode::kNotFound);
  // --scale-out with a name of one address: one piece, the same file as without.
  const std::string dir = testing::MakeTempDir("scale_out_name");
  const std::string input = dir + "/m.nii.gz";
  ASSERT_EQ(Mmt("phantom mouse " + input + " --size 24"), 0);
  ASSERT_EQ(Mmt("mesh " + input + " --surface " + dir + "/a.vtu --scale-out --server " + addresses_[1]), 0);
  ASSERT_EQ(Mmt("mesh " + input + " --surface " + dir + "/b.vtu"), 0);
  EXPECT_EQ(testing::ReadFileBytes(dir + "/a.vtu"), testing::ReadFileBytes(dir + "/b.vtu"));
  EXPECT_NE(logs_[1].str().find("(piece: slices 0 to 23)"), std::string::npos) << logs_[1].str();
}

using testing::Exchange;

TEST_F(ScaleOut, ServersCheckPieces) {
  const LabelVolume v = testing::RandomVolume({6, 6, 10}, {0, 1}, LabelType::kUint8, 3);
  auto header = [&](int64_t first, int64_t end, int smooth) {
    VolumeRequest r;
    r.geometry = v.geometry();
    r.type = v.type();
    r.job.mesh.piece = SlicePiece{first, end};
    r.job.smoothing.iterations = smooth;
    v1::MeshRequest m;
    *m.mutable_header() = MakeVolumeHeader(r);
    return m;
  };
  auto slices = [&](int64_t first, int64_t end) {
    v1::MeshRequest m;
    m.mutable_slab()->set_first_slice(first);
    m.mutable_slab()->set_slice_count(static_cast<int32_t>(end - first));
    m.mutable_slab()->set_data(std::string(reinterpret_cast<const char*>(v.slice(first)),
                                           static_cast<size_t>((end - first) * v.slice_bytes())));
    return m;
  };
  auto channel = servers_[0]->InProcessChannel();
  EXPECT_TRUE(Exchange(channel, {header(4, 8, 0), slices(4, 8)}).ok());
  struct Case {
    const char* name;
    std::vector<v1::MeshRequest> requests;
    const char* message;
  };
  for (const Case& c : std::vector<Case>{
           {"smoothing a piece", {header(4, 8, 2), slices(4, 8)}, "a piece is meshed as it comes"},
           {"past the volume", {header(4, 11, 0), slices(4, 10)}, "piece: slices [4, 11)"},
           {"one slice", {header(4, 5, 0), slices(4, 5)}, "number 2 or more"},
           {"slabs from 0", {header(4, 8, 0), slices(0, 4)}, "where slice 4 was due"},
           {"past the piece", {header(4, 8, 0), slices(4, 9)}, "does not fit the piece's slices 4 to 7"},
           {"short", {header(4, 8, 0), slices(4, 6)}, "after 2 of the piece's 4 slices"}}) {
    const grpc::Status s = Exchange(channel, c.requests);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.message), std::string::npos) << c.name << ": " << s.error_message();
  }
  // --max-voxels bounds what a server receives: a piece fits where the volume would not.
  std::ostringstream log;
  CallLimits limits;
  limits.max_voxels = 6 * 6 * 5;
  auto small = StartServer(&log, limits);
  EXPECT_TRUE(Exchange(small->InProcessChannel(), {header(4, 9, 0), slices(4, 9)}).ok());
  EXPECT_EQ(Exchange(small->InProcessChannel(), {header(3, 9, 0), slices(3, 9)}).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

}  // namespace
}  // namespace mmt
