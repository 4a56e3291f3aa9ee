// Load on an mmt-server: `--clients` threads run `--jobs` Mesh calls in all, each uploading the
// same pre-compressed volume and reading (and dropping) the responses. Prints one JSON line.
//   service_load HOST:PORT VOLUME [--clients N] [--jobs J] [--volume] [--smooth N]
#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "core/io/image_io.h"
#include "mmt/v1/mesh_service.grpc.pb.h"
#include "proto/request_messages.h"
#include "proto/slab_codec.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: service_load HOST:PORT VOLUME [--clients N] [--jobs J] [--volume]\n");
    return 2;
  }
  const std::string server = argv[1];
  int clients = 1, jobs = 4;
  bool volume_mesh = false;
  int smooth = 0;
  for (int i = 3; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--clients") && i + 1 < argc) clients = std::atoi(argv[++i]);
    if (!std::strcmp(argv[i], "--jobs") && i + 1 < argc) jobs = std::atoi(argv[++i]);
    if (!std::strcmp(argv[i], "--volume")) volume_mesh = true;
    if (!std::strcmp(argv[i], "--smooth") && i + 1 < argc) smooth = std::atoi(argv[++i]);
  }
  absl::StatusOr<mmt::LabelVolume> volume = mmt::ReadLabelVolume(argv[2]);
  if (!volume.ok()) {
    std::fprintf(stderr, "%s\n", std::string(volume.status().message()).c_str());
    return 1;
  }
  mmt::VolumeRequest request;
  request.geometry = volume->geometry();
  request.type = volume->type();
  request.codec = mmt::v1::CODEC_ZSTD;
  request.job.mesh.surface = true;
  request.job.mesh.volume = volume_mesh;
  request.job.smoothing.iterations = smooth;
  std::vector<mmt::v1::MeshRequest> messages(1);
  *messages[0].mutable_header() = mmt::MakeVolumeHeader(request);
  const auto& g = volume->geometry();
  const size_t slice = static_cast<size_t>(g.dims[0] * g.dims[1]) * mmt::LabelTypeSize(volume->type());
  const int64_t per = std::max<int64_t>(1, static_cast<int64_t>((1 << 20) / slice));
  const char* bytes = reinterpret_cast<const char*>(volume->bytes().data());
  for (int64_t k = 0; k < g.dims[2]; k += per) {
    const int64_t n = std::min(per, g.dims[2] - k);
    mmt::v1::MeshRequest m;
    m.mutable_slab()->set_first_slice(k);
    m.mutable_slab()->set_slice_count(static_cast<int32_t>(n));
    m.mutable_slab()->set_data(*mmt::CompressSlab(request.codec, std::string_view(bytes + k * slice, n * slice)));
    messages.push_back(std::move(m));
  }

  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  std::atomic<int> next{0}, failed{0};
  std::atomic<int64_t> received{0};
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&] {
      // Its own channel: its own connection, as separate clients would have.
      auto stub = mmt::v1::MeshService::NewStub(
          grpc::CreateCustomChannel(server, grpc::InsecureChannelCredentials(), args));
      while (next++ < jobs) {
        grpc::ClientContext context;
        auto stream = stub->Mesh(&context);
        std::thread reader([&] {
          mmt::v1::MeshResponse r;
          while (stream->Read(&r)) received += static_cast<int64_t>(r.ByteSizeLong());
        });
        for (const auto& m : messages) {
          if (!stream->Write(m)) break;
        }
        stream->WritesDone();
        reader.join();
        const grpc::Status s = stream->Finish();
        if (!s.ok()) {
          ++failed;
          std::fprintf(stderr, "%s\n", s.error_message().c_str());
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("{\"clients\": %d, \"jobs\": %d, \"failed\": %d, \"seconds\": %.4f, \"jobs_per_s\": %.4f, "
              "\"response_bytes\": %lld}\n",
              clients, jobs, failed.load(), seconds, jobs / seconds, static_cast<long long>(received.load()));
  return failed.load() == 0 ? 0 : 1;
}
