// A real mmt-server process under load: 16 clients, 200 requests of random sizes and options,
// some cancelled, some past their deadline, some malformed. Every request ends with the
// status its kind expects and none is lost; the server's memory returns to its baseline and
// its health stays SERVING. Then a SIGTERM in the middle of more requests: each ends with a
// status, and the server exits cleanly. Prints the figures.
#include <grpcpp/grpcpp.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/grid/label_volume.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "mmt/v1/mesh_service.grpc.pb.h"
#include "proto/mesh_messages.h"
#include "proto/request_messages.h"
#include "proto/slab_codec.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

// Sanitizers' allocators keep freed memory (quarantine) and ignore malloc_trim: the server's
// memory is reported, not checked, in sanitized builds.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

int64_t StatusKib(pid_t pid, const char* field) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field, 0) == 0) return std::stoll(line.substr(std::strlen(field) + 1));
  }
  return -1;
}

// An mmt-server process on a port it binds itself (--listen 127.0.0.1:0): the port comes
// back through --port-file, written once the server listens, so no other process can take
// it in between and the health checked below is this server's own.
class ServerProcess {
 public:
  explicit ServerProcess(std::vector<std::string> extra = {}) {
    char dir[] = "/tmp/mmt_load_XXXXXX";
    port_file_ = std::string(mkdtemp(dir)) + "/port";
    std::vector<std::string> args = {MMT_SERVER_BINARY,
                                     "--listen",
                                     "127.0.0.1:0",
                                     "--port-file",
                                     port_file_,
                                     "--workers",
                                     "2",
                                     "--max-queue",
                                     "64",
                                     "--log-level",
                                     "error",
                                     "--drain-timeout",
                                     "20",
                                     "--upload-idle-timeout",
                                     "4"};
    args.insert(args.end(), extra.begin(), extra.end());
    pid_ = fork();
    if (pid_ == 0) {
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      // stdout carries the "listening on" line; the port file is what this test reads.
      if (freopen("/dev/null", "w", stdout) == nullptr) _exit(126);
      execv(MMT_SERVER_BINARY, argv.data());
      _exit(127);
    }
    // The port file appears complete (renamed into place) after the port is bound. A server
    // that exits first fails the test at once instead of timing out.
    for (int i = 0; i < 1200 && port_ == 0; ++i) {
      std::ifstream in(port_file_);
      if (!(in >> port_)) port_ = 0;
      int status = 0;
      if (port_ == 0 && waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        break;
      }
      if (port_ == 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (port_ == 0) return;
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port_),
                                   grpc::InsecureChannelCredentials());
    channel_->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10));
  }
  ~ServerProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    std::remove(port_file_.c_str());
    std::remove(port_file_.substr(0, port_file_.rfind('/')).c_str());
  }
  bool started() const { return port_ > 0 && pid_ > 0; }
  std::shared_ptr<grpc::Channel> channel() const { return channel_; }
  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  // SIGTERM, then the exit code (-1 on timeout).
  int Terminate() {
    kill(pid_, SIGTERM);
    for (int i = 0; i < 600; ++i) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return -1;
  }
  grpc::health::v1::HealthCheckResponse::ServingStatus Health() const {
    auto stub = grpc::health::v1::Health::NewStub(channel_);
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    if (!stub->Check(&context, request, &response).ok())
      return grpc::health::v1::HealthCheckResponse::UNKNOWN;
    return response.status();
  }

 private:
  std::string port_file_;
  int port_ = 0;
  pid_t pid_ = -1;
  std::shared_ptr<grpc::Channel> channel_;
};

enum class Kind { kNormal, kCancelled, kDeadline, kMalformed };

struct Outcome {
  Kind kind;
  grpc::StatusCode code;
  bool mesh_ok;  // blocks consistent and a summary, for OK calls
};

// One request of `kind` on a random volume with random options.
Outcome RunRequest(std::shared_ptr<grpc::Channel> channel, Kind kind, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> side(6, 36);
  VolumeGeometry g;
  g.dims = {side(rng), side(rng), side(rng)};
  const int labels = std::uniform_int_distribution<int>(2, 6)(rng);
  LabelVolume volume = testing::RandomVolume(
      g.dims,
      [&] {
        std::vector<int32_t> l(labels);
        for (int i = 0; i < labels; ++i) l[i] = i;
        return l;
      }(),
      LabelType::kUint8, seed);
  VolumeRequest r;
  r.geometry = volume.geometry();
  r.type = volume.type();
  r.codec = (seed % 3 == 0) ? v1::CODEC_ZSTD : (seed % 3 == 1 ? v1::CODEC_DEFLATE : v1::CODEC_NONE);
  r.job.mesh.surface = true;
  r.job.mesh.volume = rng() % 2 == 0;
  r.job.mesh.pure_tets = r.job.mesh.volume && rng() % 2 == 0;
  if (rng() % 4 == 0) r.job.smoothing.iterations = 2;
  if (rng() % 5 == 0) r.job.simplify = SimplifyOptions{{0.5}};
  r.max_chunk_bytes = 64 << 10;

  grpc::ClientContext context;
  if (kind == Kind::kDeadline) {
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::milliseconds(50 + seed % 100));
  } else {
    // Generous: queued behind 16 clients on 2 workers, in a sanitized build, takes minutes.
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(600));
  }
  auto stub = v1::MeshService::NewStub(channel);
  auto stream = stub->Mesh(&context);
  MeshAssembler assembler;
  bool summary = false, consistent = true;
  std::thread reader([&] {
    v1::MeshResponse m;
    while (stream->Read(&m)) {
      if (m.has_summary()) summary = true;
      if (!assembler.Add(m).ok()) consistent = false;
    }
  });
  v1::MeshRequest header;
  *header.mutable_header() = MakeVolumeHeader(r);
  stream->Write(header);
  const size_t slice = static_cast<size_t>(g.dims[0] * g.dims[1]);
  const int64_t nz = g.dims[2];
  // Cancelled and deadline requests stop uploading half-way; malformed ones go wrong there.
  const int64_t upto = kind == Kind::kNormal ? nz : nz / 2;
  for (int64_t k = 0; k < upto; ++k) {
    v1::MeshRequest m;
    m.mutable_slab()->set_first_slice(k);
    m.mutable_slab()->set_slice_count(1);
    const std::string_view raw(reinterpret_cast<const char*>(volume.bytes().data()) + k * slice,
                               slice);
    m.mutable_slab()->set_data(*CompressSlab(r.codec, raw));
    if (!stream->Write(m)) break;
  }
  if (kind == Kind::kMalformed) {
    v1::MeshRequest m;
    switch (seed % 3) {
      case 0:  // out of order
        m.mutable_slab()->set_first_slice(upto + 1);
        m.mutable_slab()->set_slice_count(1);
        m.mutable_slab()->set_data(std::string(slice, '\0'));
        break;
      case 1:  // header twice
        m = header;
        break;
      default:  // corrupt payload
        m.mutable_slab()->set_first_slice(upto);
        m.mutable_slab()->set_slice_count(1);
        m.mutable_slab()->set_data(std::string(3, 'x'));
        break;
    }
    stream->Write(m);
  }
  if (kind == Kind::kCancelled) {
    std::this_thread::sleep_for(std::chrono::milliseconds(seed % 20));
    context.TryCancel();
  } else if (kind != Kind::kDeadline) {
    stream->WritesDone();
  }
  reader.join();
  const grpc::Status s = stream->Finish();
  return Outcome{kind, s.error_code(), s.ok() && summary && consistent};
}

// Hostile or broken uploaders beside the load, 4 x the server's 2 workers: idle ones send a
// header (and for some one slice), then nothing, until the server ends the call by its idle
// timeout, and start again; trickling ones send a slice every 0.5 s (an eighth of the idle
// timeout) of a volume too long to finish, until told to stop. Neither may hold a worker.
struct Uploaders {
  std::atomic<bool> stop{false};
  std::atomic<int> idled_out{0}, wrong_status{0}, trickled_slices{0};
  std::mutex mu;
  std::string first_wrong;
  std::vector<std::thread> threads;
  std::vector<grpc::ClientContext*> open;  // under mu, cancelled at Stop

  void Start(std::shared_ptr<grpc::Channel> channel, int count) {
    for (int u = 0; u < count; ++u) {
      threads.emplace_back([this, channel, u] {
        const bool trickle = u % 2 == 1;
        VolumeRequest r;
        r.geometry.dims = {32, 32, trickle ? 100000 : 64};
        r.type = LabelType::kUint8;
        r.codec = v1::CODEC_NONE;
        r.job.mesh.surface = true;
        while (!stop.load()) {
          grpc::ClientContext context;
          {
            std::lock_guard<std::mutex> lock(mu);
            if (stop.load()) break;
            open.push_back(&context);
          }
          auto stub = v1::MeshService::NewStub(channel);
          auto stream = stub->Mesh(&context);
          std::thread reader([&] {
            v1::MeshResponse m;
            while (stream->Read(&m)) {
            }
          });
          v1::MeshRequest header;
          *header.mutable_header() = MakeVolumeHeader(r);
          stream->Write(header);
          auto slice = [&](int64_t k) {
            v1::MeshRequest m;
            m.mutable_slab()->set_first_slice(k);
            m.mutable_slab()->set_slice_count(1);
            m.mutable_slab()->set_data(std::string(32 * 32, static_cast<char>(k % 3 == 0)));
            return stream->Write(m);
          };
          if (trickle) {
            for (int64_t k = 0; !stop.load() && slice(k); ++k) {
              ++trickled_slices;
              for (int t = 0; t < 50 && !stop.load(); ++t)
                std::this_thread::sleep_for(std::chrono::milliseconds(10));
            }
          } else if (u % 4 == 2) {
            slice(0);
          }
          reader.join();  // idle: the server ends the call; trickling: Stop cancels it
          const grpc::Status s = stream->Finish();
          {
            std::lock_guard<std::mutex> lock(mu);
            open.erase(std::find(open.begin(), open.end(), &context));
            const bool stopped = stop.load() && s.error_code() == grpc::StatusCode::CANCELLED;
            const bool idle_end =
                s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED &&
                s.error_message().find("--upload-idle-timeout 4") != std::string::npos;
            if (idle_end) ++idled_out;
            if (!stopped && !idle_end) {
              if (wrong_status++ == 0)
                first_wrong = std::to_string(s.error_code()) + " " + s.error_message();
            }
          }
        }
      });
    }
  }
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu);
      stop = true;
      for (grpc::ClientContext* c : open) c->TryCancel();
    }
    for (std::thread& t : threads) t.join();
  }
};

grpc::StatusCode Expected(Kind kind) {
  switch (kind) {
    case Kind::kNormal:
      return grpc::StatusCode::OK;
    case Kind::kCancelled:
      return grpc::StatusCode::CANCELLED;
    case Kind::kDeadline:
      return grpc::StatusCode::DEADLINE_EXCEEDED;
    case Kind::kMalformed:
      return grpc::StatusCode::INVALID_ARGUMENT;
  }
  return grpc::StatusCode::UNKNOWN;
}

TEST(LoadTest, SixteenClientsTwoHundredRequests) {
  ServerProcess server;
  ASSERT_TRUE(server.started()) << "mmt-server did not report its port";
  ASSERT_EQ(server.Health(), grpc::health::v1::HealthCheckResponse::SERVING);
  // The server builds its case tables at start, so its idle footprint is the baseline.
  const int64_t baseline = StatusKib(server.pid(), "VmRSS:");

  // The load comes over its own connection, closed before the memory is measured again.
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  auto load_channel = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(server.port()),
                                                grpc::InsecureChannelCredentials(), args);
  constexpr int kRequests = 200, kClients = 16;
  // The idle and trickling uploaders, on their own connection, throughout the load.
  Uploaders uploaders;
  uploaders.Start(grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(server.port()),
                                            grpc::InsecureChannelCredentials(), args),
                  4 * 2);
  std::vector<Outcome> outcomes(kRequests);
  std::atomic<int> next{0};
  std::vector<std::thread> clients;
  const auto start = std::chrono::steady_clock::now();
  for (int c = 0; c < kClients; ++c) {
    clients.emplace_back([&] {
      for (int i; (i = next++) < kRequests;) {
        const int roll = i % 10;
        const Kind kind = roll < 6    ? Kind::kNormal
                          : roll == 6 ? Kind::kCancelled
                          : roll == 7 ? Kind::kDeadline
                                      : Kind::kMalformed;
        outcomes[i] = RunRequest(load_channel, kind, 1000 + i);
      }
    });
  }
  for (std::thread& t : clients) t.join();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  uploaders.Stop();
  load_channel.reset();
  // Every idle upload ended by the idle timeout, naming it, or by the test's cancel at the end;
  // the tricklers kept sending throughout.
  EXPECT_EQ(uploaders.wrong_status.load(), 0) << uploaders.first_wrong;
  EXPECT_GT(uploaders.idled_out.load(), 0);
  EXPECT_GT(uploaders.trickled_slices.load(), 0);

  std::map<std::string, int> by_status;
  int expected = 0, good_meshes = 0, normal = 0;
  for (const Outcome& o : outcomes) {
    ++by_status[absl::StatusCodeToString(static_cast<absl::StatusCode>(o.code))];
    expected += o.code == Expected(o.kind);
    if (o.kind == Kind::kNormal) {
      ++normal;
      good_meshes += o.mesh_ok;
    }
  }
  EXPECT_EQ(expected, kRequests);
  EXPECT_EQ(good_meshes, normal);
  EXPECT_EQ(server.Health(), grpc::health::v1::HealthCheckResponse::SERVING);
  // Idle again: the memory comes back (the idle server trims), to within what fragmentation
  // keeps resident; the peak is some 50 times that margin.
  constexpr int64_t kMarginKib = 32 * 1024;
  int64_t final_rss = StatusKib(server.pid(), "VmRSS:");
  for (int i = 0; i < 50 && !kSanitized && final_rss >= baseline + kMarginKib; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    final_rss = StatusKib(server.pid(), "VmRSS:");
  }
  const int64_t peak = StatusKib(server.pid(), "VmHWM:");
  if (!kSanitized) {
    EXPECT_LT(final_rss, baseline + kMarginKib) << "baseline " << baseline << " KiB";
  }
  std::ostringstream figures;
  figures << "load: " << kRequests << " requests from " << kClients << " clients in " << seconds
          << " s, beside " << 4 * 2 << " idle or trickling uploaders ("
          << uploaders.idled_out.load() << " idle uploads ended by --upload-idle-timeout, "
          << uploaders.trickled_slices.load() << " trickled slices);";
  for (const auto& [status, n] : by_status) figures << " " << status << " " << n;
  figures << "; server RSS: baseline " << baseline / 1024 << " MiB, peak " << peak / 1024
          << " MiB, after " << final_rss / 1024 << " MiB";
  std::printf("%s\n", figures.str().c_str());
  ::testing::Test::RecordProperty("figures", figures.str());

  // SIGTERM with requests in flight: each ends with a status, the server exits 0.
  std::vector<Outcome> late(32);
  std::atomic<int> late_next{0};
  std::vector<std::thread> late_clients;
  for (int c = 0; c < 8; ++c) {
    late_clients.emplace_back([&] {
      for (int i; (i = late_next++) < 32;)
        late[i] = RunRequest(server.channel(), Kind::kNormal, 5000 + i);
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  EXPECT_EQ(server.Terminate(), 0);
  for (std::thread& t : late_clients) t.join();
  std::map<std::string, int> late_status;
  for (const Outcome& o : late) {
    ++late_status[absl::StatusCodeToString(static_cast<absl::StatusCode>(o.code))];
    EXPECT_TRUE(o.code == grpc::StatusCode::OK || o.code == grpc::StatusCode::UNAVAILABLE ||
                o.code == grpc::StatusCode::CANCELLED)
        << absl::StatusCodeToString(static_cast<absl::StatusCode>(o.code));
    if (o.code == grpc::StatusCode::OK) {
      EXPECT_TRUE(o.mesh_ok);
    }
  }
  std::printf("SIGTERM with 32 requests from 8 clients:");
  for (const auto& [status, n] : late_status) std::printf(" %s %d", status.c_str(), n);
  std::printf("\n");
}

}  // namespace
}  // namespace mmt
