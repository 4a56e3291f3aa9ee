#include "client/scale_out.h"

#include <netdb.h>
#include <sys/socket.h>
#include <arpa/inet.h>

#include <algorithm>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>

#include "absl/strings/str_format.h"
#include "core/execution_context.h"
#include "core/mesh_pipeline.h"
#include "core/sweep/piece_stitching.h"

namespace mmt {
namespace {

// The pieces' progress, averaged per phase (a phase a piece has not reached counts as 0).
class PieceProgress {
 public:
  PieceProgress(size_t pieces, const std::function<void(std::string_view, double)>& out)
      : pieces_(pieces), out_(out) {}

  std::function<void(std::string_view, double)> For(size_t piece) {
    if (!out_) return nullptr;
    return [this, piece](std::string_view phase, double fraction) {
      std::lock_guard<std::mutex> lock(mu_);
      std::vector<double>& f = phases_[std::string(phase)];
      f.resize(pieces_, 0.0);
      f[piece] = fraction;
      double sum = 0;
      for (double x : f) sum += x;
      out_(phase, sum / static_cast<double>(pieces_));
    };
  }

 private:
  std::mutex mu_;
  size_t pieces_;
  const std::function<void(std::string_view, double)>& out_;
  std::map<std::string, std::vector<double>> phases_;
};

}  // namespace

std::string HostOfTarget(const std::string& host_port) {
  std::string target = host_port;
  if (target.rfind("dns:///", 0) == 0) target = target.substr(7);
  std::string host = target.substr(0, target.rfind(':'));
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  return host;
}

absl::StatusOr<std::vector<std::string>> ResolveServers(const std::string& host_port) {
  const size_t colon = host_port.rfind(':');
  if (colon == std::string::npos || colon + 1 == host_port.size() || HostOfTarget(host_port).empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("'%s' must be HOST:PORT", host_port));
  }
  const std::string host = HostOfTarget(host_port);
  const std::string port = host_port.substr(colon + 1);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (const int e = getaddrinfo(host.c_str(), port.c_str(), &hints, &found); e != 0) {
    return absl::NotFoundError(absl::StrFormat("cannot resolve '%s': %s", host_port, gai_strerror(e)));
  }
  std::vector<std::string> out;
  for (const addrinfo* a = found; a != nullptr; a = a->ai_next) {
    char text[INET6_ADDRSTRLEN] = {};
    if (a->ai_family == AF_INET) {
      const auto* in = reinterpret_cast<const sockaddr_in*>(a->ai_addr);
      inet_ntop(AF_INET, &in->sin_addr, text, sizeof(text));
      out.push_back(absl::StrFormat("ipv4:%s:%d", text, ntohs(in->sin_port)));
    } else if (a->ai_family == AF_INET6) {
      const auto* in = reinterpret_cast<const sockaddr_in6*>(a->ai_addr);
      inet_ntop(AF_INET6, &in->sin6_addr, text, sizeof(text));
      out.push_back(absl::StrFormat("ipv6:[%s]:%d", text, ntohs(in->sin6_port)));
    }
  }
  freeaddrinfo(found);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  if (out.empty()) return absl::NotFoundError(absl::StrFormat("'%s' has no address", host_port));
  return out;
}

absl::StatusOr<RemoteMeshes> MeshAcrossServers(
    const LabelVolume& volume, const MeshJobOptions& job, const RemoteOptions& options,
    const std::vector<std::string>& servers,
    const std::function<void(std::string_view, double)>& progress,
    const std::function<void(const std::string&)>& note,
    std::vector<std::shared_ptr<grpc::Channel>> channels) {
  if (servers.empty()) return absl::InvalidArgumentError("scale-out needs at least one server");
  if (!channels.empty() && channels.size() != servers.size()) {
    return absl::InvalidArgumentError("one channel per server");
  }
  if (absl::Status s = ValidateMeshJobOptions(job); !s.ok()) return s;
  // The grid that is meshed, here: the pieces are meshed as they come.
  std::optional<LabelVolume> prepared;
  if (job.mesh.crop.has_value() || job.mesh.downsample != 1) {
    if (progress) progress("prepare", -1);
    absl::StatusOr<LabelVolume> p = PrepareVolume(volume, job.mesh);
    if (!p.ok()) return p.status();
    prepared = *std::move(p);
  }
  const LabelVolume& meshed = prepared.has_value() ? *prepared : volume;
  const std::vector<SlicePiece> layout =
      SplitIntoPieces(meshed.geometry().dims[2], static_cast<int>(servers.size()));

  MeshJobOptions piece_job;
  piece_job.mesh = job.mesh;
  piece_job.mesh.crop.reset();
  piece_job.mesh.downsample = 1;
  auto group = std::make_shared<CallGroup>();
  PieceProgress piece_progress(layout.size(), progress);
  std::vector<absl::StatusOr<RemoteMeshes>> results(layout.size(), absl::UnknownError("not run"));
  std::mutex mu;
  std::optional<size_t> first_failure;  // the piece whose failure cancelled the others
  std::function<void(const std::string&)> piece_note;  // one line at a time
  if (note) {
    piece_note = [&mu, &note](const std::string& line) {
      std::lock_guard<std::mutex> lock(mu);
      note(line);
    };
  }
  std::vector<std::thread> calls;
  for (size_t i = 0; i < layout.size(); ++i) {
    calls.emplace_back([&, i] {
      MeshJobOptions j = piece_job;
      j.mesh.piece = layout[i];
      RemoteOptions o = options;
      o.server = servers[i];
      o.group = group;
      // The calls run at once: the cores shared among them, not a decoder per core each.
      o.decoders = std::max<int>(
          1, static_cast<int>(std::max(1u, std::thread::hardware_concurrency()) / layout.size()));
      results[i] = MeshRemotely(meshed, j, o, piece_progress.For(i), piece_note,
                                channels.empty() ? nullptr : channels[i]);
      if (!results[i].ok()) {
        {
          std::lock_guard<std::mutex> lock(mu);
          if (!first_failure.has_value()) first_failure = i;
        }
        group->Cancel();
      }
    });
  }
  for (std::thread& t : calls) t.join();
  if (first_failure.has_value()) {
    const absl::Status& s = results[*first_failure].status();
    return absl::Status(s.code(), absl::StrFormat("piece %d of %d (slices %d to %d): %s",
                                                  *first_failure + 1, layout.size(),
                                                  layout[*first_failure].first_slice,
                                                  layout[*first_failure].end_slice - 1, s.message()));
  }

  RemoteMeshes out;
  out.result.mesh_geometry = meshed.geometry();
  std::vector<InterfaceMesh> surfaces;
  std::vector<VolumeMesh> volumes;
  std::map<std::string, double> slowest;  // per server phase, over the pieces
  for (absl::StatusOr<RemoteMeshes>& r : results) {
    surfaces.push_back(std::move(r->result.surface));
    volumes.push_back(std::move(r->result.volume));
    out.attempts = std::max(out.attempts, r->attempts);
    out.sent_bytes += r->sent_bytes;
    out.received_bytes += r->received_bytes;
    out.mesh_encoding = r->mesh_encoding;  // plain when any server sent plain
    for (const auto& [name, seconds] : r->server_timings) slowest[name] = std::max(slowest[name], seconds);
  }
  for (const absl::StatusOr<RemoteMeshes>& r : results) {
    if (r->mesh_encoding == v1::MESH_ENCODING_PLAIN) out.mesh_encoding = v1::MESH_ENCODING_PLAIN;
  }
  results.clear();
  if (job.mesh.surface) {
    absl::StatusOr<InterfaceMesh> s = StitchSurfacePieces(std::move(surfaces), layout);
    if (!s.ok()) return s.status();
    out.result.surface = *std::move(s);
  }
  if (job.mesh.volume) {
    absl::StatusOr<VolumeMesh> v = StitchVolumePieces(std::move(volumes), layout);
    if (!v.ok()) return v.status();
    out.result.volume = *std::move(v);
  }
  for (const auto& [name, seconds] : slowest) out.server_timings.push_back({name, seconds});

  ExecutionContext context;
  if (progress) context.set_progress_callback(progress);
  absl::StatusOr<RefinedMeshes> refined = RefineMeshes(job, context, &out.result);
  if (!refined.ok()) return refined.status();
  out.refined = *std::move(refined);
  return out;
}

}  // namespace mmt
