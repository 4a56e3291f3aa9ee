// The meshing service, in-process and on a real loopback port: remote meshes equal local ones
// byte for byte, streaming is real, malformed streams end with INVALID_ARGUMENT, cancellation
// and deadlines free the worker, a full server refuses at once, concurrent clients succeed,
// draining shows in health.
#include <arpa/inet.h>
#include <grpcpp/grpcpp.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <future>
#include <set>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "client/remote_mesh.h"
#include "core/fe/fe_stage.h"
#include "core/grid/phantom.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "mmt/v1/mesh_service.grpc.pb.h"
#include "proto/request_messages.h"
#include "proto/slab_codec.h"
#include "proto/status_conversion.h"
#include "server/mesh_server.h"
#include "spdlog/sinks/null_sink.h"
#include "spdlog/sinks/ostream_sink.h"
#include "spdlog/spdlog.h"
#include "tests/call_support.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

using Stream = grpc::ClientReaderWriter<v1::MeshRequest, v1::MeshResponse>;

std::unique_ptr<MeshServer> StartServer(int workers, int max_queue, bool port = false,
                                        CallLimits limits = {}, bool metrics = false) {
  ServerOptions o;
  if (metrics) o.metrics_address = "127.0.0.1:0";
  o.listen = port ? "127.0.0.1:0" : "";
  o.workers = workers;
  o.max_queue = max_queue;
  o.job_threads = 2;
  o.limits = limits;
  o.log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
  absl::StatusOr<std::unique_ptr<MeshServer>> s = MeshServer::Start(o);
  EXPECT_TRUE(s.ok()) << s.status();
  return std::move(s).value();
}

using testing::SameBytes;

bool SameSurface(const InterfaceMesh& a, const InterfaceMesh& b) {
  return SameBytes(a.positions, b.positions) && SameBytes(a.triangles, b.triangles) &&
         SameBytes(a.labels, b.labels);
}

bool SameVolume(const VolumeMesh& a, const VolumeMesh& b) {
  return SameBytes(a.positions, b.positions) && SameBytes(a.tets, b.tets) &&
         SameBytes(a.tet_regions, b.tet_regions) && SameBytes(a.pyramids, b.pyramids) &&
         SameBytes(a.pyramid_regions, b.pyramid_regions) && SameBytes(a.prisms, b.prisms) &&
         SameBytes(a.prism_regions, b.prism_regions) && SameBytes(a.face_triangles, b.face_triangles) &&
         SameBytes(a.face_triangle_labels, b.face_triangle_labels) && SameBytes(a.face_quads, b.face_quads) &&
         SameBytes(a.face_quad_labels, b.face_quad_labels);
}

MeshJobOptions Job(bool volume, int smooth, std::vector<double> simplify = {}) {
  MeshJobOptions job;
  job.mesh.threads = 1;
  job.mesh.surface = true;
  job.mesh.volume = volume;
  job.smoothing.iterations = smooth;
  if (!simplify.empty()) {
    SimplifyOptions s;
    s.fractions = simplify;
    job.simplify = s;
  }
  return job;
}

absl::StatusOr<RemoteMeshes> Remote(std::shared_ptr<grpc::Channel> channel, const LabelVolume& v,
                                    const MeshJobOptions& job, uint32_t chunk = kDefaultChunkBytes,
                                    v1::MeshEncoding encoding = v1::MESH_ENCODING_COMPACT) {
  RemoteOptions o;
  o.server = "in-process";
  o.chunk_bytes = chunk;
  o.mesh_encoding = encoding;
  o.retries = 0;
  return MeshRemotely(v, job, o, nullptr, nullptr, channel);
}

// Header and slabs of one slice each, uncompressed.
v1::MeshRequest Header(const LabelVolume& v, const MeshJobOptions& job, uint32_t chunk = 0) {
  VolumeRequest r;
  r.geometry = v.geometry();
  r.type = v.type();
  r.codec = v1::CODEC_NONE;
  r.job = job;
  r.max_chunk_bytes = chunk == 0 ? kDefaultChunkBytes : chunk;
  v1::MeshRequest m;
  *m.mutable_header() = MakeVolumeHeader(r);
  return m;
}

v1::MeshRequest Slice(const LabelVolume& v, int64_t k) {
  const size_t bytes = static_cast<size_t>(v.geometry().dims[0] * v.geometry().dims[1]) * LabelTypeSize(v.type());
  v1::MeshRequest m;
  m.mutable_slab()->set_first_slice(k);
  m.mutable_slab()->set_slice_count(1);
  m.mutable_slab()->set_data(std::string(reinterpret_cast<const char*>(v.bytes().data()) + k * bytes, bytes));
  return m;
}

using testing::Exchange;

class Service : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    mouse_ = new LabelVolume(MousePhantom(48).value());
  }
  static void TearDownTestSuite() { delete mouse_; }
  static LabelVolume* mouse_;
};
LabelVolume* Service::mouse_ = nullptr;

TEST_F(Service, RemoteMeshesEqualLocalOnesByteForByte) {
  auto server = StartServer(2, 4, /*port=*/true);
  const auto loopback = grpc::CreateChannel("127.0.0.1:" + std::to_string(server->port()),
                                            grpc::InsecureChannelCredentials());
  struct Case {
    const char* name;
    MeshJobOptions job;
    const LabelVolume* volume;
  };
  MeshJobOptions pure = Job(true, 0);
  pure.mesh.pure_tets = true;
  MeshJobOptions prepared = Job(true, 0);  // the grid map is the cropped, downsampled grid's
  prepared.mesh.crop = CropBox{{3, 2, 5}, {45, 30, 40}};
  prepared.mesh.downsample = 2;
  prepared.mesh.exclude = {};
  // A mirrored, rotated, offset grid with uneven spacing: the map's every term matters.
  VolumeGeometry g = mouse_->geometry();
  g.spacing = {0.3, 0.7, 1.1};
  g.origin = {-12.5, 3.25, 100.125};
  const double c = std::cos(0.3), s = std::sin(0.3);
  g.direction = {c, -s, 0, s, c, 0, 0, 0, -1};
  LabelVolume mirrored = LabelVolume::Create(g, mouse_->type()).value();
  std::memcpy(mirrored.mutable_bytes().data(), mouse_->bytes().data(), mouse_->bytes().size());
  const std::vector<Case> cases = {
      Case{"surface+volume", Job(true, 0), mouse_},  Case{"pure", pure, mouse_},
      Case{"prepared", prepared, mouse_},            Case{"mirrored", Job(true, 0), &mirrored},
      Case{"smoothed", Job(true, 3), mouse_},        Case{"mirrored smoothed", Job(true, 2), &mirrored},
      Case{"simplified", Job(false, 2, {0.5, 0.2}), mouse_},
      Case{"simplified, volume unsmoothed", Job(true, 0, {0.3}), mouse_}};
  // Under ThreadSanitizer, one case per streaming path: lattice, smoothed, levels.
  const std::set<std::string> thread_sanitized = {"surface+volume", "smoothed", "simplified"};
  for (const Case& c : cases) {
    if (testing::kThreadSanitizedBuild && !thread_sanitized.contains(c.name)) continue;
    ExecutionContext context;
    MeshResult local = MeshVolume(*c.volume, c.job.mesh, context).value();
    RefinedMeshes refined = RefineMeshes(c.job, context, &local).value();
    for (v1::MeshEncoding encoding : {v1::MESH_ENCODING_PLAIN, v1::MESH_ENCODING_COMPACT}) {
      // Plain, as before, for the first cases; loopback for the first only (time).
      if (encoding == v1::MESH_ENCODING_PLAIN && &c - cases.data() > 1 && &c - cases.data() != 4) continue;
      for (auto channel : {server->InProcessChannel(), loopback}) {
        if (channel == loopback && &c != cases.data()) continue;
        const std::string name = absl::StrCat(c.name, encoding == v1::MESH_ENCODING_COMPACT ? " compact" : " plain");
        // A small chunk bound, so that meshes span many blocks.
        absl::StatusOr<RemoteMeshes> remote = Remote(channel, *c.volume, c.job, 64 << 10, encoding);
        ASSERT_TRUE(remote.ok()) << name << ": " << remote.status();
        EXPECT_EQ(remote->mesh_encoding, encoding) << name;
        if (refined.levels.empty()) {
          EXPECT_TRUE(SameSurface(remote->result.surface, local.surface)) << name;
        } else {
          ASSERT_EQ(remote->refined.levels.size(), refined.levels.size());
          for (size_t l = 0; l < refined.levels.size(); ++l) {
            EXPECT_TRUE(SameSurface(remote->refined.levels[l].mesh, refined.levels[l].mesh)) << name << l;
            EXPECT_EQ(remote->refined.levels[l].max_error_mm, refined.levels[l].max_error_mm);
          }
        }
        EXPECT_TRUE(SameVolume(remote->result.volume, local.volume)) << name;
        if (c.job.mesh.volume) {
          EXPECT_GT(remote->result.volume.num_cells(), 0u) << name;
        }
        EXPECT_EQ(remote->refined.smoothing_limited_moves, refined.smoothing_limited_moves);
        EXPECT_FALSE(remote->server_report.empty());
      }
    }
  }
}

// Old clients (no mesh_encoding in the header) get today's plain blocks; compact blocks carry
// packed arrays only, grid points alone for an unsmoothed mesh, and a fraction of the bytes.
TEST_F(Service, CompactBlocksOnlyWhenAskedAndAFractionOfTheBytes) {
  auto server = StartServer(1, 4);
  const MeshJobOptions job = Job(true, 0);
  int64_t bytes[2] = {0, 0};
  for (v1::MeshEncoding encoding : {v1::MESH_ENCODING_PLAIN, v1::MESH_ENCODING_COMPACT}) {
    v1::MeshRequest header = Header(*mouse_, job);
    if (encoding == v1::MESH_ENCODING_PLAIN) {
      header.mutable_header()->clear_mesh_encoding();  // as an old client sends it
    } else {
      header.mutable_header()->set_mesh_encoding(encoding);
    }
    std::vector<v1::MeshRequest> requests = {header};
    for (int64_t k = 0; k < mouse_->geometry().dims[2]; ++k) requests.push_back(Slice(*mouse_, k));
    std::vector<v1::MeshResponse> responses;
    grpc::ClientContext context;
    auto stub = v1::MeshService::NewStub(server->InProcessChannel());
    auto stream = stub->Mesh(&context);
    std::thread reader([&] {
      for (v1::MeshResponse r; stream->Read(&r);) responses.push_back(r);
    });
    for (const v1::MeshRequest& m : requests) stream->Write(m);
    stream->WritesDone();
    reader.join();
    const grpc::Status status = stream->Finish();
    ASSERT_TRUE(status.ok()) << status.error_message();
    int blocks = 0;
    for (const v1::MeshResponse& r : responses) {
      if (r.has_summary()) {
        EXPECT_EQ(r.summary().mesh_encoding(), encoding);
        bytes[encoding] = r.summary().response_bytes();
      }
      if (r.has_volume_vertices()) {
        ++blocks;
        const v1::VolumeVertices& v = r.volume_vertices();
        if (encoding == v1::MESH_ENCODING_PLAIN) {
          EXPECT_FALSE(v.positions().empty());
          EXPECT_EQ(v.count(), 0);
          EXPECT_TRUE(v.packed_grid().empty());
        } else {
          EXPECT_TRUE(v.positions().empty());
          EXPECT_GT(v.count(), 0);
          EXPECT_FALSE(v.packed_grid().empty());
          EXPECT_TRUE(v.packed_positions().empty()) << "unsmoothed: the grid points say it all";
        }
      }
      if (r.has_volume_cells()) {
        EXPECT_EQ(r.volume_cells().vertices().empty(), encoding == v1::MESH_ENCODING_COMPACT);
        EXPECT_EQ(r.volume_cells().packed_regions().empty(), encoding == v1::MESH_ENCODING_PLAIN);
      }
    }
    EXPECT_GT(blocks, 0);
  }
  EXPECT_LT(bytes[1] * 5, bytes[0]) << "compact " << bytes[1] << " bytes, plain " << bytes[0];
}

TEST_F(Service, StreamingIsReal) {
  auto server = StartServer(1, 0);
  const LabelVolume big = SpheresPhantom(80, 4).value();  // its surface is many chunks
  MeshJobOptions job = Job(false, 0);
  grpc::ClientContext context;
  auto stub = v1::MeshService::NewStub(server->InProcessChannel());
  std::unique_ptr<Stream> stream = stub->Mesh(&context);
  std::atomic<int> blocks{0};
  int64_t triangles = 0;
  std::thread reader([&] {
    v1::MeshResponse r;
    while (stream->Read(&r)) {
      if (r.has_surface_triangles()) {
        ++blocks;
        triangles += static_cast<int64_t>(r.surface_triangles().vertices().size() / 12);
        EXPECT_LE(r.ByteSizeLong(), 64u << 10);
      }
    }
  });
  ASSERT_TRUE(stream->Write(Header(big, job, 64 << 10)));
  const int64_t nz = big.geometry().dims[2];
  int64_t sent_before_first_block = -1;
  for (int64_t k = 0; k < nz; ++k) {
    if (k == nz - 1) {
      // Wait (a while) for a block before sending the last slice.
      for (int i = 0; i < 500 && blocks.load() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      if (blocks.load() > 0) sent_before_first_block = k;
    }
    ASSERT_TRUE(stream->Write(Slice(big, k)));
  }
  stream->WritesDone();
  reader.join();
  ASSERT_TRUE(stream->Finish().ok());
  EXPECT_EQ(sent_before_first_block, nz - 1) << "no mesh came back before the upload ended";
  ExecutionContext local_context;
  const MeshResult local = MeshVolume(big, job.mesh, local_context).value();
  EXPECT_EQ(triangles, static_cast<int64_t>(local.surface.num_triangles()));
  EXPECT_GT(blocks.load(), 10);
}

TEST_F(Service, MalformedStreamsEndWithInvalidArgument) {
  auto server = StartServer(1, 2);
  auto channel = server->InProcessChannel();
  const LabelVolume small = SpheresPhantom(8, 3).value();
  const MeshJobOptions job = Job(false, 0);
  const v1::MeshRequest header = Header(small, job);
  struct Case {
    const char* name;
    std::vector<v1::MeshRequest> requests;
    const char* message;
  };
  std::vector<Case> cases;
  cases.push_back({"empty stream", {}, "ended before the volume header"});
  cases.push_back({"no header", {Slice(small, 0)}, "first request must be the volume header"});
  cases.push_back({"header twice", {header, header}, "header was sent twice"});
  cases.push_back({"out of order", {header, Slice(small, 1)}, "where slice 0 was due"});
  {
    v1::MeshRequest short_slab = Slice(small, 0);
    short_slab.mutable_slab()->mutable_data()->pop_back();
    cases.push_back({"wrong byte count", {header, short_slab}, "its slices need"});
  }
  {
    v1::MeshRequest h = header;
    h.mutable_header()->set_dims(0, int64_t{1} << 24);
    h.mutable_header()->set_dims(1, int64_t{1} << 24);
    h.mutable_header()->set_dims(2, int64_t{1} << 24);
    cases.push_back({"dims overflow", {h}, "too large"});
  }
  {
    v1::MeshRequest h = header;
    h.mutable_header()->set_label_type(static_cast<v1::LabelType>(99));
    cases.push_back({"unknown label type", {h}, "label type"});
  }
  cases.push_back({"upload ends early", {header, Slice(small, 0), Slice(small, 1)}, "ended after 2 of"});
  {
    v1::MeshRequest h = header;
    h.mutable_header()->set_codec(v1::CODEC_ZSTD);
    v1::MeshRequest junk = Slice(small, 0);
    cases.push_back({"corrupt zstd", {h, junk}, "zstd"});
  }
  {
    std::vector<v1::MeshRequest> all = {header};
    for (int64_t k = 0; k < small.geometry().dims[2]; ++k) all.push_back(Slice(small, k));
    v1::MeshRequest extra = Slice(small, 0);
    extra.mutable_slab()->set_first_slice(small.geometry().dims[2]);
    all.push_back(extra);
    cases.push_back({"slab after the last", all, "after the volume's last slice"});
  }
  {
    v1::MeshRequest h = header;
    h.mutable_header()->mutable_options()->mutable_smoothing()->set_lambda(2);
    cases.push_back({"bad option", {h}, "lambda"});
  }
  // Compressed slabs damaged: each refusal says how.
  const std::string raw = Slice(small, 0).slab().data();
  auto compressed = [&](v1::Codec codec, const std::string& data) {
    v1::MeshRequest h = header;
    h.mutable_header()->set_codec(codec);
    v1::MeshRequest m = Slice(small, 0);
    m.mutable_slab()->set_data(data);
    return std::vector<v1::MeshRequest>{h, m};
  };
  const std::string deflated = *CompressSlab(v1::CODEC_DEFLATE, raw);
  const std::string zstd = *CompressSlab(v1::CODEC_ZSTD, raw);
  cases.push_back({"deflate without its checksum tail",
                   compressed(v1::CODEC_DEFLATE, deflated.substr(0, deflated.size() - 4)),
                   "Adler-32 checksum tail"});
  cases.push_back({"deflate cut in the middle",
                   compressed(v1::CODEC_DEFLATE, deflated.substr(0, deflated.size() / 2)),
                   "cut short"});
  {
    std::string bad = deflated;
    bad.back() = static_cast<char>(bad.back() ^ 1);
    cases.push_back({"deflate checksum changed", compressed(v1::CODEC_DEFLATE, bad),
                     "does not match its Adler-32"});
  }
  cases.push_back({"deflate with bytes after it", compressed(v1::CODEC_DEFLATE, deflated + "xy"),
                   "2 bytes after"});
  cases.push_back(
      {"zstd cut short", compressed(v1::CODEC_ZSTD, zstd.substr(0, zstd.size() - 3)), "cut short"});
  {
    std::string bad = zstd;
    bad[bad.size() - 1] = static_cast<char>(bad[bad.size() - 1] ^ 1);  // its content checksum
    cases.push_back({"zstd checksum changed", compressed(v1::CODEC_ZSTD, bad), "checksum"});
  }
  cases.push_back({"empty first request", {v1::MeshRequest()}, "first request is empty"});
  cases.push_back({"empty request after the header",
                   {header, v1::MeshRequest()},
                   "is empty (neither a header nor a slab)"});
  {
    v1::MeshRequest h = header;
    h.mutable_header()->mutable_options()->mutable_simplification()->add_fractions(0.5);
    h.mutable_header()->mutable_options()->mutable_simplification()->set_min_angle_deg(70);
    cases.push_back({"min_angle_deg 70", {h}, "min_angle_deg is 70: it must be below 60"});
  }
  for (const std::vector<double>& d : {std::vector<double>{1, 0.5, 0, 0, 1, 0, 0, 0, 1},   // sheared
                                      std::vector<double>{2, 0, 0, 0, 2, 0, 0, 0, 2}}) {  // scaled
    v1::MeshRequest h = header;
    h.mutable_header()->clear_direction();
    for (double x : d) h.mutable_header()->add_direction(x);
    cases.push_back({"direction not orthonormal", {h}, "not orthonormal"});
  }
  {
    v1::MeshRequest h = header;
    h.mutable_header()->set_dims(0, (int64_t{1} << 24) + 1);
    cases.push_back({"dims beyond 2^24", {h}, "2^24"});
  }
  for (const Case& c : cases) {
    const grpc::Status s = Exchange(channel, c.requests);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.message), std::string::npos) << c.name << ": " << s.error_message();
  }
  // The server is still there and well.
  EXPECT_TRUE(Remote(channel, small, job).ok());
}

// Opens a call that waits for its client: header and one slice, then nothing. Its job parks
// (no worker held) until the call is cancelled or the upload idles out.
struct HeldCall {
  grpc::ClientContext context;
  std::unique_ptr<v1::MeshService::Stub> stub;
  std::unique_ptr<Stream> stream;
  std::thread reader;
  grpc::Status status;

  HeldCall(std::shared_ptr<grpc::Channel> channel, const LabelVolume& v, const MeshJobOptions& job) {
    stub = v1::MeshService::NewStub(channel);
    stream = stub->Mesh(&context);
    reader = std::thread([this] {
      v1::MeshResponse r;
      while (stream->Read(&r)) {
      }
    });
    stream->Write(Header(v, job));
    stream->Write(Slice(v, 0));
  }
  grpc::Status Cancel() {
    context.TryCancel();
    reader.join();
    return stream->Finish();
  }
};

// A call whose job holds its worker: the whole volume uploaded, then smoothing for a very
// long time (until cancelled). Returns once the smoothing has begun, past the upload, so the
// job no longer waits for its client.
struct BusyCall {
  grpc::ClientContext context;
  std::unique_ptr<v1::MeshService::Stub> stub;
  std::unique_ptr<Stream> stream;
  std::thread reader;

  BusyCall(std::shared_ptr<grpc::Channel> channel, const LabelVolume& v) {
    stub = v1::MeshService::NewStub(channel);
    stream = stub->Mesh(&context);
    MeshJobOptions job;
    job.mesh.surface = true;
    job.smoothing.iterations = 20000;  // minutes of work; cancelled long before
    stream->Write(Header(v, job));
    for (int64_t k = 0; k < v.geometry().dims[2]; ++k) stream->Write(Slice(v, k));
    stream->WritesDone();
    std::promise<void> smoothing;
    reader = std::thread([this, &smoothing] {
      v1::MeshResponse r;
      bool told = false;
      while (stream->Read(&r)) {
        if (!told && r.has_progress() && r.progress().phase() == "smooth") {
          told = true;
          smoothing.set_value();
        }
      }
      if (!told) smoothing.set_value();
    });
    smoothing.get_future().wait();
  }
  grpc::Status Cancel() {
    context.TryCancel();
    reader.join();
    return stream->Finish();
  }
};

void WaitForRunning(MeshServer* server, int calls) {
  for (int i = 0; i < 500 && server->active_calls() < calls; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
}

// Whether the server gets down to `calls` calls alive within a few seconds.
bool WaitForCalls(MeshServer* server, int calls) {
  for (int i = 0; i < 500 && server->active_calls() != calls; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return server->active_calls() == calls;
}

// Whether the server has no call and no job left within 30 s (sanitized builds are slow).
bool WaitForIdle(MeshServer* server) {
  for (int i = 0; i < 3000 && !server->idle(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return server->idle();
}

TEST_F(Service, CancellationAndDeadlineFreeTheWorker) {
  // The server's log, to check what it says of cancelled calls.
  std::ostringstream log;
  ServerOptions so;
  so.listen = "";
  so.workers = 1;
  so.max_queue = 0;
  so.job_threads = 2;
  so.log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::ostream_sink_mt>(log));
  std::unique_ptr<MeshServer> server = MeshServer::Start(so).value();
  auto channel = server->InProcessChannel();
  const MeshJobOptions job = Job(true, 0);
  {
    HeldCall held(channel, *mouse_, job);
    WaitForRunning(server.get(), 1);
    EXPECT_EQ(held.Cancel().error_code(), grpc::StatusCode::CANCELLED);
  }
  // The client sees CANCELLED at once; the server's job then stops and frees the one worker.
  ASSERT_TRUE(WaitForIdle(server.get()));
  absl::StatusOr<RemoteMeshes> next = Remote(channel, *mouse_, job);
  EXPECT_TRUE(next.ok()) << next.status();
  ASSERT_TRUE(WaitForIdle(server.get()));
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(300));
    // The upload stops after one slice: the job waits until the deadline ends it.
    const grpc::Status s = [&] {
      auto stub = v1::MeshService::NewStub(channel);
      std::unique_ptr<Stream> stream = stub->Mesh(&context);
      stream->Write(Header(*mouse_, job));
      stream->Write(Slice(*mouse_, 0));
      v1::MeshResponse r;
      while (stream->Read(&r)) {
      }
      return stream->Finish();
    }();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  }
  ASSERT_TRUE(WaitForCalls(server.get(), 0));
  next = Remote(channel, *mouse_, job);
  EXPECT_TRUE(next.ok()) << next.status();
  server.reset();
  // Logged as what they were: not as uploads that ended early.
  const std::string text = log.str();
  EXPECT_NE(text.find("CANCELLED"), std::string::npos) << text;
  EXPECT_NE(text.find("DEADLINE_EXCEEDED"), std::string::npos) << text;
  EXPECT_EQ(text.find("upload ended after"), std::string::npos) << text;
}

TEST_F(Service, AFullServerRefusesAtOnceWithARetryHint) {
  auto server = StartServer(1, 0);
  auto channel = server->InProcessChannel();
  const MeshJobOptions job = Job(false, 0);
  BusyCall held(channel, *mouse_);
  grpc::ClientContext context;
  const auto start = std::chrono::steady_clock::now();
  const grpc::Status s = Exchange(channel, {Header(*mouse_, job)}, &context);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("--max-queue"), std::string::npos) << s.error_message();
  EXPECT_LT(seconds, 2.0);
  const auto& trailers = context.GetServerTrailingMetadata();
  EXPECT_NE(trailers.find(kRetryAfterMetadata), trailers.end());
  held.Cancel();
}

// Idle and trickling uploaders, 4 x workers of them, hold no worker: a normal request alongside
// them is served within its deadline (before the change it queued behind them until its
// deadline). The idle ones end by --upload-idle-timeout, with a status naming it; the
// tricklers, which keep sending, go on until cancelled.
TEST_F(Service, IdleAndTricklingUploadersHoldNoWorker) {
  ServerOptions o;
  o.listen = "";
  o.workers = 2;
  o.max_queue = 16;
  o.job_threads = 1;
  o.upload_idle_timeout = absl::Seconds(3);
  o.log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
  std::unique_ptr<MeshServer> server = MeshServer::Start(o).value();
  auto channel = server->InProcessChannel();
  const MeshJobOptions job = Job(true, 0);
  const int kUploaders = 4 * o.workers;
  std::vector<std::unique_ptr<HeldCall>> idle;
  for (int i = 0; i < kUploaders / 2; ++i)
    idle.push_back(std::make_unique<HeldCall>(channel, *mouse_, job));
  // Tricklers: one slice every 150 ms (a twentieth of the idle timeout), each a little work.
  std::atomic<bool> stop{false};
  std::vector<std::thread> tricklers;
  std::vector<grpc::Status> trickled(kUploaders / 2);
  for (int i = 0; i < kUploaders / 2; ++i) {
    tricklers.emplace_back([&, i] {
      grpc::ClientContext context;
      auto stub = v1::MeshService::NewStub(channel);
      std::unique_ptr<Stream> stream = stub->Mesh(&context);
      std::thread reader([&] {
        v1::MeshResponse r;
        while (stream->Read(&r)) {
        }
      });
      stream->Write(Header(*mouse_, job));
      for (int64_t k = 0; !stop.load() && k < mouse_->geometry().dims[2]; ++k) {
        if (!stream->Write(Slice(*mouse_, k))) break;
        for (int t = 0; t < 15 && !stop.load(); ++t)
          std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      context.TryCancel();
      reader.join();
      trickled[i] = stream->Finish();
    });
  }
  WaitForRunning(server.get(), kUploaders);
  // A normal small request, with a deadline: served, while all of the above go on.
  const LabelVolume small = SpheresPhantom(24, 3).value();
  RemoteOptions ro;
  ro.server = "in-process";
  ro.retries = 0;
  ro.deadline_s = 60;
  absl::StatusOr<RemoteMeshes> normal = MeshRemotely(small, job, ro, nullptr, nullptr, channel);
  EXPECT_TRUE(normal.ok()) << normal.status();
  // The idle uploads end by the idle timeout, naming the flag.
  for (auto& call : idle) {
    call->reader.join();
    const grpc::Status s = call->stream->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
    EXPECT_NE(s.error_message().find("--upload-idle-timeout 3"), std::string::npos)
        << s.error_message();
  }
  stop = true;
  for (std::thread& t : tricklers) t.join();
  for (const grpc::Status& s : trickled)
    EXPECT_EQ(s.error_code(), grpc::StatusCode::CANCELLED) << s.error_message();
  EXPECT_TRUE(WaitForIdle(server.get()));
}

TEST_F(Service, LimitsNameTheFlag) {
  CallLimits limits;
  limits.max_voxels = 1000;
  auto server = StartServer(1, 0, false, limits);
  grpc::Status s = Exchange(server->InProcessChannel(), {Header(*mouse_, Job(false, 0))});
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("--max-voxels"), std::string::npos) << s.error_message();

  limits = CallLimits();
  limits.max_labels = 3;
  server = StartServer(1, 0, false, limits);
  absl::StatusOr<RemoteMeshes> r = Remote(server->InProcessChannel(), *mouse_, Job(false, 0));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("--max-labels"), std::string::npos) << r.status();

  limits = CallLimits();
  limits.max_output_bytes = 100000;
  server = StartServer(1, 0, false, limits);
  r = Remote(server->InProcessChannel(), *mouse_, Job(false, 0));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(r.status().message().find("--max-output-bytes"), std::string::npos) << r.status();
}

TEST_F(Service, EightConcurrentClientsAllSucceed) {
  auto server = StartServer(2, 8, /*port=*/true);
  const std::string address = "127.0.0.1:" + std::to_string(server->port());
  const MeshJobOptions job = Job(true, 0);
  ExecutionContext context;
  const MeshResult local = MeshVolume(*mouse_, job.mesh, context).value();
  std::vector<std::thread> clients;
  std::atomic<int> good{0};
  for (int c = 0; c < 8; ++c) {
    clients.emplace_back([&] {
      RemoteOptions o;
      o.server = address;
      o.retries = 0;
      absl::StatusOr<RemoteMeshes> r = MeshRemotely(*mouse_, job, o, nullptr, nullptr);
      if (r.ok() && SameSurface(r->result.surface, local.surface) && SameVolume(r->result.volume, local.volume)) {
        ++good;
      } else if (!r.ok()) {
        ADD_FAILURE() << r.status();
      }
    });
  }
  for (std::thread& t : clients) t.join();
  EXPECT_EQ(good.load(), 8);
}

TEST_F(Service, HealthIsNotServingWhileDrainingButLive) {
  auto server = StartServer(1, 1);
  auto channel = server->InProcessChannel();
  auto health = grpc::health::v1::Health::NewStub(channel);
  auto check = [&](const std::string& service) {
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    EXPECT_TRUE(health->Check(&context, request, &response).ok());
    return response.status();
  };
  EXPECT_EQ(check(""), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ(check("mmt.v1.MeshService"), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ(check(kLivenessService), grpc::health::v1::HealthCheckResponse::SERVING);
  HeldCall held(channel, *mouse_, Job(false, 0));
  WaitForRunning(server.get(), 1);
  server->BeginDrain();
  EXPECT_EQ(check(""), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(check("mmt.v1.MeshService"), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(check(kLivenessService), grpc::health::v1::HealthCheckResponse::SERVING);
  // New work is refused while the call in flight goes on.
  const grpc::Status refused = Exchange(channel, {Header(*mouse_, Job(false, 0))});
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_TRUE(WaitForCalls(server.get(), 1));
  held.Cancel();
  server->Stop(absl::Now() + absl::Seconds(5));
}

// The command line against a real port: the same files as a local run, the report's
// measures the same, one clear line for a server that is not there.
TEST_F(Service, CommandLineRemoteRunWritesTheSameFiles) {
  auto server = StartServer(2, 4, /*port=*/true);
  const std::string dir = testing::MakeTempDir("service_cli");
  const std::string input = dir + "/m.nii.gz";
  auto run = [](const std::string& args) {
    return std::system((std::string(MMT_BINARY) + " " + args + " -q 2>" + "/dev/null").c_str());
  };
  ASSERT_EQ(run("phantom mouse " + input + " --size 32"), 0);
  const std::string remote = " --server 127.0.0.1:" + std::to_string(server->port());
  for (const std::string& options : {std::string(""), std::string(" --smooth 2 --pure-tets"),
                                     std::string(" --simplify 0.3")}) {
    // Every upload codec and mesh encoding writes the same files.
    const std::vector<std::pair<std::string, std::string>> runs = {
        {"local", ""},
        {"remote", remote},
        {"plain", remote + " --mesh-encoding plain --codec deflate"},
        {"none", remote + " --codec none"}};
    for (const auto& [where, flags] : runs) {
      const std::string out = dir + "/" + where;
      ASSERT_EQ(run("mesh " + input + " --surface " + out + ".vtu --volume " + out + "_v.msh" +
                    " --region-surfaces " + out + "_regions --report " + out + ".json" + options + flags),
                0)
          << where << options;
    }
    for (const char* where : {"remote", "plain", "none"}) {
      const std::string at = dir + "/" + where;
      EXPECT_EQ(testing::ReadFileBytes(dir + "/local.vtu"), testing::ReadFileBytes(at + ".vtu")) << where << options;
      EXPECT_EQ(testing::ReadFileBytes(dir + "/local_v.msh"), testing::ReadFileBytes(at + "_v.msh")) << where << options;
      EXPECT_EQ(testing::ReadFileBytes(dir + "/local_regions/region_5.stl"),
                testing::ReadFileBytes(at + "_regions/region_5.stl")) << where << options;
    }
    EXPECT_NE(testing::ReadFileBytes(dir + "/remote.json").find("\"encoding\": \"compact\""), std::string::npos);
    EXPECT_NE(testing::ReadFileBytes(dir + "/plain.json").find("\"encoding\": \"plain\""), std::string::npos);
    // The reports agree but for timings and the files' names.
    auto measures = [](const std::string& path) {
      std::string j = testing::ReadFileBytes(path);
      j = j.substr(0, j.find("\"timings\""));
      for (size_t at; (at = j.find("remote.vtu")) != std::string::npos;) j.replace(at, 6, "local");
      return j;
    };
    EXPECT_TRUE(measures(dir + "/local.json") == measures(dir + "/remote.json")) << options;
  }
  const std::string err = dir + "/err.txt";
  const int code = std::system((std::string(MMT_BINARY) + " mesh " + input + " --surface " + dir +
                                "/x.vtu --server 127.0.0.1:1 --retries 0 2>" + err).c_str());
  EXPECT_NE(code, 0);
  const std::string message = testing::ReadFileBytes(err);
  EXPECT_EQ(std::count(message.begin(), message.end(), '\n'), 1) << message;
  EXPECT_NE(message.find("UNAVAILABLE"), std::string::npos) << message;
}

// MeshOptions.fe: the server tetrahedralizes each level and streams the FE meshes as volume
// blocks of level (surface level + 1), plain or compact; they equal the local FE stage's, byte
// for byte, next to the lattice volume mesh (level 0) when that is asked for too.
TEST_F(Service, FeMeshesFromTheServerEqualLocalOnes) {
  auto server = StartServer(1, 4);
  const LabelVolume mouse = MousePhantom(32).value();
  MeshJobOptions levels = Job(false, 3, {0.5, 0.2});
  levels.fe = FeMeshOptions();
  levels.fe->exclude = levels.mesh.exclude;
  MeshJobOptions whole = Job(true, 2);  // no levels: the smoothed surface's FE mesh, level 1
  whole.mesh.pure_tets = true;
  whole.fe = FeMeshOptions();
  whole.fe->exclude = whole.mesh.exclude;
  whole.fe->max_edge_mm = 3.0;
  whole.fe->radius_edge_ratio = 1.8;
  for (const MeshJobOptions* job : {&levels, &whole}) {
    // Under ThreadSanitizer, the levels' streaming races in RemoteMeshesEqualLocalOnes; here
    // the FE blocks next to the lattice blocks.
    if (testing::kThreadSanitizedBuild && job == &levels) continue;
    ExecutionContext context;
    MeshResult local = MeshVolume(mouse, job->mesh, context).value();
    RefinedMeshes refined = RefineMeshes(*job, context, &local).value();
    const std::vector<FeLevelMesh> fe =
        TetrahedralizeLevels(local.surface, refined.levels, *job->fe, context).value();
    ASSERT_EQ(fe.size(), std::max<size_t>(1, refined.levels.size()));
    // One encoding each (time under ASan): compact for the levels, plain for the whole surface.
    for (v1::MeshEncoding encoding : {v1::MESH_ENCODING_PLAIN, v1::MESH_ENCODING_COMPACT}) {
      if ((encoding == v1::MESH_ENCODING_COMPACT) != (job == &levels)) continue;
      const std::string name =
          absl::StrCat(job == &levels ? "levels" : "whole",
                       encoding == v1::MESH_ENCODING_COMPACT ? " compact" : " plain");
      absl::StatusOr<RemoteMeshes> remote =
          Remote(server->InProcessChannel(), mouse, *job, 64 << 10, encoding);
      ASSERT_TRUE(remote.ok()) << name << ": " << remote.status();
      ASSERT_EQ(remote->fe.size(), fe.size()) << name;
      for (size_t l = 0; l < fe.size(); ++l) {
        EXPECT_EQ(remote->fe[l].level, fe[l].level) << name;
        EXPECT_EQ(remote->fe[l].fraction, fe[l].fraction) << name;
        EXPECT_GT(remote->fe[l].mesh.tets.size(), 0u) << name;
        EXPECT_GT(remote->fe[l].seconds, 0.0) << name;
        EXPECT_TRUE(SameVolume(remote->fe[l].mesh, fe[l].mesh)) << name << " level " << l;
      }
      EXPECT_TRUE(SameVolume(remote->result.volume, local.volume)) << name;
      if (job->mesh.volume) {
        EXPECT_GT(remote->result.volume.num_cells(), 0u) << name;
      }
      EXPECT_NE(remote->server_report.find("fe_volumes"), std::string::npos) << name;
    }
  }
  // The blocks' levels as the .proto says: 0 for the lattice mesh, k + 1 for level k's FE mesh.
  std::set<int32_t> vertex_levels, cell_levels, face_levels;
  v1::Summary summary;
  {
    auto stub = v1::MeshService::NewStub(server->InProcessChannel());
    grpc::ClientContext context;
    std::unique_ptr<Stream> stream = stub->Mesh(&context);
    ASSERT_TRUE(stream->Write(Header(mouse, whole)));
    for (int64_t k = 0; k < mouse.geometry().dims[2]; ++k)
      ASSERT_TRUE(stream->Write(Slice(mouse, k)));
    stream->WritesDone();
    for (v1::MeshResponse r; stream->Read(&r);) {
      if (r.has_volume_vertices()) vertex_levels.insert(r.volume_vertices().level());
      if (r.has_volume_cells()) cell_levels.insert(r.volume_cells().level());
      if (r.has_volume_faces()) face_levels.insert(r.volume_faces().level());
      if (r.has_summary()) summary = r.summary();
    }
    const grpc::Status s = stream->Finish();
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  EXPECT_EQ(vertex_levels, (std::set<int32_t>{0, 1}));
  EXPECT_EQ(cell_levels, (std::set<int32_t>{0, 1}));
  EXPECT_EQ(face_levels, (std::set<int32_t>{0, 1}));
  ASSERT_EQ(summary.fe_size(), 1);
  EXPECT_EQ(summary.fe(0).level(), 1);
  EXPECT_GT(summary.fe(0).tetrahedra(), 0);
  EXPECT_GT(summary.fe(0).min_dihedral_deg(), 0.0);
  EXPECT_LE(summary.fe(0).min_dihedral_deg(), summary.fe(0).min_dihedral_p1_deg());
  // Bad FE options and FE on a piece are refused with INVALID_ARGUMENT.
  for (int bad = 0; bad < 3; ++bad) {
    v1::MeshRequest header = Header(mouse, whole);
    v1::FeOptions* fe = header.mutable_header()->mutable_options()->mutable_fe();
    if (bad == 0) fe->set_quality(0.5);
    if (bad == 1) fe->set_max_edge_mm(-1);
    if (bad == 2) {
      MeshJobOptions piece = Job(true, 0);
      piece.mesh.pure_tets = true;
      header = Header(mouse, piece);
      header.mutable_header()->mutable_options()->mutable_fe()->set_volume(true);
      header.mutable_header()->mutable_piece()->set_first_slice(0);
      header.mutable_header()->mutable_piece()->set_end_slice(10);
    }
    const grpc::Status refused = Exchange(server->InProcessChannel(), {header});
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
        << bad << refused.error_message();
  }
}

// `mmt mesh --fe-volume --server`: the server's FE meshes, written as a local run writes them.
TEST_F(Service, CommandLineRemoteFeRunWritesTheSameFiles) {
  auto server = StartServer(1, 4, /*port=*/true);
  const std::string dir = testing::MakeTempDir("service_fe_cli");
  const std::string input = dir + "/m.nii.gz";
  auto run = [](const std::string& args) {
    return std::system((std::string(MMT_BINARY) + " " + args + " -q 2>" + "/dev/null").c_str());
  };
  ASSERT_EQ(run("phantom mouse " + input + " --size 32"), 0);
  const std::string remote = " --server 127.0.0.1:" + std::to_string(server->port());
  for (const auto& [where, flags] : std::vector<std::pair<std::string, std::string>>{
           {"local", ""}, {"remote", remote}, {"plain", remote + " --mesh-encoding plain"}}) {
    ASSERT_EQ(run("mesh " + input + " --smooth 3 --simplify 0.5,0.2 --fe-volume " + dir + "/" +
                  where + ".msh --report " + dir + "/" + where + ".json" + flags),
              0)
        << where;
  }
  for (const char* where : {"remote", "plain"}) {
    for (const char* level : {"_0.5.msh", "_0.2.msh"}) {
      const std::string local = testing::ReadFileBytes(dir + "/local" + level);
      EXPECT_FALSE(local.empty());
      EXPECT_TRUE(local == testing::ReadFileBytes(dir + "/" + where + level)) << where << level;
    }
    // The server made them: its timings list the FE stage.
    const std::string report = testing::ReadFileBytes(dir + "/" + where + ".json");
    EXPECT_NE(report.find("fe_volumes"), std::string::npos);
    EXPECT_NE(report.find("\"server_timings\""), std::string::npos);
    EXPECT_NE(report.substr(report.find("\"server_timings\"")).find("\"fe_s\""), std::string::npos)
        << report;
  }
}

// --preview: the server draws the picture (Summary.preview_png), the same bytes as a local run.
TEST_F(Service, PreviewFromTheServerEqualsTheLocalOne) {
  auto server = StartServer(2, 4, /*port=*/true);
  const std::string dir = testing::MakeTempDir("service_preview");
  const std::string input = dir + "/m.nii.gz";
  auto run = [](const std::string& args) {
    return std::system((std::string(MMT_BINARY) + " " + args + " -q 2>" + "/dev/null").c_str());
  };
  ASSERT_EQ(run("phantom mouse " + input + " --size 24"), 0);
  const std::string remote = " --server 127.0.0.1:" + std::to_string(server->port());
  for (const std::string& options : {std::string(" --volume " + dir + "/v.vtu --preview-cut y"),
                                     std::string(" --smooth 1 --preview-size 640x480"),
                                     std::string(" --simplify 0.2")}) {
    for (const std::string& where : {std::string("local"), std::string("remote")}) {
      ASSERT_EQ(run("mesh " + input + " --surface " + dir + "/s.vtu --preview " + dir + "/" + where +
                    ".png --report " + dir + "/" + where + ".json" + options +
                    (where == "remote" ? remote : "")),
                0)
          << where << options;
    }
    const std::string png = testing::ReadFileBytes(dir + "/local.png");
    EXPECT_EQ(png.substr(1, 3), "PNG");
    EXPECT_TRUE(png == testing::ReadFileBytes(dir + "/remote.png")) << options;
    // Drawn by the server: its timings (in the report's server_timings) have preview_s.
    const std::string report = testing::ReadFileBytes(dir + "/remote.json");
    const size_t first = report.find("\"preview_s\"");
    ASSERT_NE(first, std::string::npos);
    EXPECT_NE(report.find("\"preview_s\"", first + 1), std::string::npos) << report;
  }
  server->Stop(absl::Now() + absl::Seconds(5));
}

// GET http://127.0.0.1:port/metrics, the body.
std::string FetchMetrics(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    close(fd);
    return "";
  }
  const std::string request = "GET /metrics HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n";
  (void)!write(fd, request.data(), request.size());
  std::string response;
  char buffer[4096];
  for (ssize_t n; (n = read(fd, buffer, sizeof(buffer))) > 0;) response.append(buffer, n);
  close(fd);
  return response;
}

TEST_F(Service, MetricsCountRequestsBytesAndElements) {
  auto server = StartServer(1, 0, false, {}, /*metrics=*/true);
  ASSERT_GT(server->metrics_port(), 0);
  ASSERT_TRUE(Remote(server->InProcessChannel(), *mouse_, Job(true, 0)).ok());
  EXPECT_EQ(Exchange(server->InProcessChannel(), {}).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  const std::string m = FetchMetrics(server->metrics_port());
  EXPECT_NE(m.find("mmt_requests_total{code=\"OK\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("mmt_requests_total{code=\"INVALID_ARGUMENT\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("mmt_voxels_total " + std::to_string(mouse_->geometry().voxel_count())), std::string::npos) << m;
  EXPECT_NE(m.find("mmt_active_jobs 0"), std::string::npos) << m;
  EXPECT_NE(m.find("mmt_job_seconds_count 1"), std::string::npos) << m;
  for (const std::string name : {"mmt_elements_total ", "mmt_bytes_received_total ", "mmt_bytes_sent_total "}) {
    const size_t at = m.find("\n" + name);  // the sample, not its # HELP line
    ASSERT_NE(at, std::string::npos) << name;
    EXPECT_GT(std::stod(m.substr(at + 1 + name.size())), 0.0) << name;
  }
}

}  // namespace
}  // namespace mmt
