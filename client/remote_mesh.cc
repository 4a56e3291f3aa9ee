#include "client/remote_mesh.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/transport_diagnosis.h"
#include "core/grid/grid_transform.h"
#include "mmt/v1/mesh_service.grpc.pb.h"
#include "proto/mesh_messages.h"
#include "proto/slab_codec.h"
#include "proto/status_conversion.h"

namespace mmt {
namespace {

using DeadlineClock = std::chrono::system_clock;

struct Attempt {
  absl::Status status;
  bool retryable = false;
  double retry_after_s = 0;
  RemoteMeshes meshes;
};

// One call: upload while a second thread reads.
Attempt Call(v1::MeshService::Stub* stub, const LabelVolume& volume, const VolumeRequest& request,
             const VolumeGeometry& meshed, const RemoteOptions& o,
             std::optional<DeadlineClock::time_point> deadline,
             const std::function<void(std::string_view, double)>& progress) {
  Attempt a;
  grpc::ClientContext context;
  if (deadline.has_value()) context.set_deadline(*deadline);
  if (!o.token.empty()) context.AddMetadata("authorization", "Bearer " + o.token);
  if (o.group != nullptr && !o.group->Join(&context)) {
    a.status = absl::CancelledError("another piece of the run failed");
    return a;
  }
  struct Leave {
    CallGroup* group;
    grpc::ClientContext* context;
    ~Leave() {
      if (group != nullptr) group->Leave(context);
    }
  } leave{o.group.get(), &context};
  std::unique_ptr<grpc::ClientReaderWriter<v1::MeshRequest, v1::MeshResponse>> stream =
      stub->Mesh(&context);

  // Grid points are the join's (pieces); a whole volume's meshes need positions alone.
  MeshAssembler assembler{GridTransform(meshed), /*keep_grid=*/request.job.mesh.piece.has_value()};
  {
    // Decoding overlaps the transfer (the meshes' places reserved from the voxels meshed), on
    // a thread per core: one thread's decoding falls behind the stream and is left over when
    // it ends.
    const std::optional<SlicePiece>& piece = request.job.mesh.piece;
    const int64_t slices =
        piece ? std::min(meshed.dims[2], piece->end_slice - piece->first_slice) : meshed.dims[2];
    assembler.ReserveFor(meshed.dims[0] * meshed.dims[1] * slices,
                         request.job.mesh.surface && !request.job.simplify.has_value(),
                         request.job.mesh.volume,
                         o.decoders > 0
                             ? o.decoders
                             : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  }
  v1::Summary summary;
  bool have_summary = false;
  absl::Status read_error;
  int64_t received = 0, sent = 0;
  std::thread reader([&] {
    v1::MeshResponse r;
    while (stream->Read(&r)) {
      received += static_cast<int64_t>(r.ByteSizeLong());
      if (r.has_progress()) {
        if (progress) progress(r.progress().phase(), r.progress().fraction());
      } else if (r.has_summary()) {
        summary = std::move(*r.mutable_summary());
        have_summary = true;
      } else if (absl::Status s = assembler.Add(std::move(r)); !s.ok()) {
        read_error = s;
        context.TryCancel();
        return;
      }
    }
  });

  // Header, then slabs of whole slices (the piece's), about slab_bytes each.
  v1::MeshRequest header;
  *header.mutable_header() = MakeVolumeHeader(request);
  sent += static_cast<int64_t>(header.ByteSizeLong());
  bool writing = stream->Write(header);
  const VolumeGeometry& g = volume.geometry();
  const size_t slice_bytes =
      static_cast<size_t>(g.dims[0] * g.dims[1]) * LabelTypeSize(volume.type());
  const int64_t per_slab = std::max<int64_t>(1, static_cast<int64_t>(o.slab_bytes / slice_bytes));
  const std::string_view bytes(reinterpret_cast<const char*>(volume.bytes().data()),
                               volume.bytes().size());
  const std::optional<SlicePiece>& piece = request.job.mesh.piece;
  const int64_t first = piece ? piece->first_slice : 0, end = piece ? piece->end_slice : g.dims[2];
  for (int64_t k = first; writing && k < end; k += per_slab) {
    const int64_t n = std::min(per_slab, end - k);
    absl::StatusOr<std::string> data =
        CompressSlab(request.codec, bytes.substr(k * slice_bytes, n * slice_bytes));
    if (!data.ok()) {
      a.status = data.status();
      context.TryCancel();
      writing = false;
      break;
    }
    v1::MeshRequest m;
    v1::Slab* slab = m.mutable_slab();
    slab->set_first_slice(k);
    slab->set_slice_count(static_cast<int32_t>(n));
    slab->set_data(*std::move(data));
    sent += static_cast<int64_t>(m.ByteSizeLong());
    writing = stream->Write(m);  // false: the server has ended the call (its status says why)
    if (progress)
      progress("upload", static_cast<double>(k + n - first) / static_cast<double>(end - first));
  }
  if (writing) stream->WritesDone();
  reader.join();
  const grpc::Status status = stream->Finish();
  if (!a.status.ok()) return a;
  if (!read_error.ok()) {
    a.status = read_error;
    return a;
  }
  if (!status.ok()) {
    a.status = FromGrpcStatus(status);
    a.retryable = status.error_code() == grpc::StatusCode::UNAVAILABLE;
    // A TLS failure or a TLS server spoken to in plaintext is UNAVAILABLE too, but permanent:
    // said so, not retried. (The server's own UNAVAILABLE, a drain, names itself.)
    if (a.retryable && o.server != "in-process" &&
        status.error_message().find("shutting down") == std::string::npos) {
      if (std::optional<absl::Status> why =
              DiagnoseTransportFailure(o.server, o.tls, status.error_message())) {
        a.status = *why;
        a.retryable = false;
        return a;
      }
    }
    const auto& trailers = context.GetServerTrailingMetadata();
    const auto hint = trailers.find(kRetryAfterMetadata);
    if (status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED && hint != trailers.end()) {
      a.retryable = true;
      a.retry_after_s =
          std::atof(std::string(hint->second.data(), hint->second.size()).c_str()) / 1000.0;
    }
    return a;
  }
  if (!have_summary) {
    a.status = absl::DataLossError("the server ended the call without a summary");
    return a;
  }
  if (absl::Status s =
          assembler.Finish(static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
      !s.ok()) {
    a.status = s;
    return a;
  }
  // The meshes as a local run holds them.
  auto& surfaces = assembler.surfaces();
  RemoteMeshes& m = a.meshes;
  if (request.job.simplify.has_value()) {
    const size_t asked = std::max<size_t>(
        1, request.job.simplify->fractions.size() + request.job.simplify->target_triangles.size());
    for (int i = 0; i < summary.levels_size(); ++i) {
      SimplifyLevel level;
      level.fraction = summary.levels(i).fraction();
      level.target_triangles = summary.levels(i).target_triangles();
      level.max_error_mm = summary.levels(i).max_collapse_error_mm();
      level.mesh = std::move(surfaces[i + 1]);
      m.refined.levels.push_back(std::move(level));
    }
    if (m.refined.levels.size() != asked) {
      a.status = absl::DataLossError(absl::StrFormat(
          "the server sent %d surface levels, %d were asked for", m.refined.levels.size(), asked));
      return a;
    }
  } else if (request.job.mesh.surface) {
    m.result.surface = std::move(surfaces[0]);
  }
  m.result.volume = std::move(assembler.volume());
  if (request.job.fe.has_value()) {
    const size_t asked = std::max<size_t>(1, m.refined.levels.size());
    std::map<int32_t, VolumeMesh>& volumes = assembler.volumes();
    for (const v1::FeMeshSummary& f : summary.fe()) {
      FeLevelMesh fe;
      fe.level = f.level() - 1;
      if (fe.level < 0 || static_cast<size_t>(fe.level) > m.refined.levels.size() ||
          (fe.level == 0) != m.refined.levels.empty()) {
        a.status = absl::DataLossError(
            absl::StrFormat("the server sent an FE mesh of level %d", f.level()));
        return a;
      }
      if (fe.level > 0) {
        fe.fraction = m.refined.levels[fe.level - 1].fraction;
        fe.target_triangles = m.refined.levels[fe.level - 1].target_triangles;
      }
      fe.seconds = f.seconds();
      fe.mesh = std::move(volumes[f.level()]);
      if (static_cast<int64_t>(fe.mesh.tets.size()) != f.tetrahedra()) {
        a.status = absl::DataLossError(absl::StrFormat(
            "the server's FE mesh of level %d has %d tetrahedra, its summary says %d", f.level(),
            fe.mesh.tets.size(), f.tetrahedra()));
        return a;
      }
      m.fe.push_back(std::move(fe));
    }
    // A server that does not know MeshOptions.fe sends none: they are made here then.
    if (summary.fe_size() > 0 && m.fe.size() != asked) {
      a.status = absl::DataLossError(
          absl::StrFormat("the server sent %d FE meshes, %d were asked for", m.fe.size(), asked));
      return a;
    }
  }
  m.refined.smoothing_limited_moves = summary.smoothing_limited_moves();
  for (const v1::Timing& t : summary.timings()) {
    m.server_timings.push_back({t.name(), t.seconds()});
    if (t.name() == "smooth_s") m.refined.smooth_s = t.seconds();
    if (t.name() == "simplify_s") m.refined.simplify_s = t.seconds();
  }
  m.server_report = summary.report_json();
  m.preview_png = summary.preview_png();
  m.sent_bytes = sent;
  m.received_bytes = received;
  m.mesh_encoding = summary.mesh_encoding();
  return a;
}

}  // namespace

void CallGroup::Cancel() {
  std::lock_guard<std::mutex> lock(mu_);
  cancelled_ = true;
  for (grpc::ClientContext* c : calls_) c->TryCancel();
}

bool CallGroup::cancelled() const {
  std::lock_guard<std::mutex> lock(mu_);
  return cancelled_;
}

bool CallGroup::Join(grpc::ClientContext* context) {
  std::lock_guard<std::mutex> lock(mu_);
  if (cancelled_) return false;
  calls_.insert(context);
  return true;
}

void CallGroup::Leave(grpc::ClientContext* context) {
  std::lock_guard<std::mutex> lock(mu_);
  calls_.erase(context);
}

std::shared_ptr<grpc::Channel> MakeChannel(const RemoteOptions& o) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 30000);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10000);
  // A name with several addresses (a headless Service): calls spread over all of them.
  args.SetLoadBalancingPolicyName("round_robin");
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (o.tls) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = o.tls_ca;
    ssl.pem_private_key = o.tls_key;
    ssl.pem_cert_chain = o.tls_cert;
    credentials = grpc::SslCredentials(ssl);
    if (!o.tls_target_name.empty()) args.SetSslTargetNameOverride(o.tls_target_name);
  }
  return grpc::CreateCustomChannel(o.server, credentials, args);
}

absl::StatusOr<RemoteMeshes> MeshRemotely(
    const LabelVolume& volume, const MeshJobOptions& job, const RemoteOptions& o,
    const std::function<void(std::string_view, double)>& progress,
    const std::function<void(const std::string&)>& note, std::shared_ptr<grpc::Channel> channel) {
  VolumeRequest request;
  request.geometry = volume.geometry();
  request.type = volume.type();
  request.codec = o.codec;
  request.job = job;
  request.max_chunk_bytes = o.chunk_bytes;
  request.mesh_encoding = o.mesh_encoding;
  absl::StatusOr<VolumeGeometry> meshed = MeshedGeometry(volume.geometry(), job.mesh);
  if (!meshed.ok()) return meshed.status();

  if (channel == nullptr) channel = MakeChannel(o);
  std::unique_ptr<v1::MeshService::Stub> stub = v1::MeshService::NewStub(channel);
  std::optional<DeadlineClock::time_point> deadline;
  if (o.deadline_s > 0) {
    deadline = DeadlineClock::now() + std::chrono::duration_cast<DeadlineClock::duration>(
                                  std::chrono::duration<double>(o.deadline_s));
  }
  for (int attempt = 0;; ++attempt) {
    Attempt a = Call(stub.get(), volume, request, *meshed, o, deadline, progress);
    if (a.status.ok()) {
      a.meshes.result.mesh_geometry = *meshed;
      a.meshes.attempts = attempt + 1;
      return std::move(a.meshes);
    }
    const bool time_left = !deadline.has_value() || DeadlineClock::now() < *deadline;
    const bool stopped = o.group != nullptr && o.group->cancelled();
    if (!a.retryable || attempt >= o.retries || !time_left || stopped) {
      return absl::Status(a.status.code(), absl::StrCat("server ", o.server, ": ",
                                                        absl::StatusCodeToString(a.status.code()),
                                                        ": ", a.status.message()));
    }
    // Exponential backoff from 0.25 s, at most 10 s, no sooner than the server suggests.
    double wait = std::max(a.retry_after_s, std::min(10.0, 0.25 * std::pow(2.0, attempt)));
    if (deadline.has_value()) {
      wait = std::min(wait, std::chrono::duration<double>(*deadline - DeadlineClock::now()).count());
    }
    if (note) {
      note(absl::StrFormat("server %s: %s (%s); retrying in %.2f s", o.server,
                           absl::StatusCodeToString(a.status.code()), a.status.message(), wait));
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, wait)));
  }
}

}  // namespace mmt
