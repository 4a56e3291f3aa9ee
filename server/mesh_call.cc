#include "server/mesh_call.h"

#include <chrono>
#include <utility>

#include "absl/strings/str_format.h"
#include "core/fe/fe_stage.h"
#include "core/grid/grid_transform.h"
#include "core/io/report_json.h"
#include "core/measure/mesh_statistics.h"
#include "core/measure/triangle_shape.h"
#include "core/measure/volume_statistics.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "core/render/preview.h"
#include "core/status_macros.h"
#include "proto/slab_codec.h"
#include "proto/slab_stream.h"
#include "proto/status_conversion.h"
#include "spdlog/spdlog.h"

namespace mmt {
namespace {

// Slabs received and not yet meshed, at most: beyond, reading pauses (so the client's
// writes wait, by HTTP/2 flow control).
constexpr size_t kInboxSlabs = 2;
// Responses queued behind the one being written, at most, in multiples of the chunk bound.
constexpr size_t kOutboxChunks = 2;

double Seconds(absl::Duration d) { return absl::ToDoubleSeconds(d); }

// Chunks of a streaming sweep, straight to the encoder; counts what went.
class StreamingSink final : public MeshSink {
 public:
  explicit StreamingSink(MeshEncoder* encoder) : encoder_(encoder) {}
  void set_transform(const GridTransform& t) { transform_.emplace(t); }

  absl::Status OnSurfaceChunk(const SurfaceChunk& c) override {
    surface_vertices = c.vertices.first_new() + static_cast<int64_t>(c.vertices.num_new());
    surface_triangles += static_cast<int64_t>(c.triangles.size());
    return encoder_->SurfaceChunk(c, *transform_);
  }
  absl::Status OnVolumeChunk(const VolumeChunk& c) override {
    volume.vertices = c.vertices.first_new() + static_cast<int64_t>(c.vertices.num_new());
    volume.tets += static_cast<int64_t>(c.tets.size());
    volume.pyramids += static_cast<int64_t>(c.pyramids.size());
    volume.prisms += static_cast<int64_t>(c.prisms.size());
    volume.face_triangles += static_cast<int64_t>(c.face_triangles.size());
    volume.face_quads += static_cast<int64_t>(c.face_quads.size());
    return encoder_->VolumeChunk(c, *transform_);
  }

  int64_t surface_vertices = 0, surface_triangles = 0;
  VolumeStatistics volume;

 private:
  MeshEncoder* encoder_;
  std::optional<GridTransform> transform_;
};

// Whole meshes, for smoothing or simplification; the transform is known once the pipeline is.
class WholeSink final : public MeshSink {
 public:
  void Start(const GridTransform& t) { builder_.emplace(t); }
  absl::Status OnSurfaceChunk(const SurfaceChunk& c) override {
    return builder_->OnSurfaceChunk(c);
  }
  absl::Status OnVolumeChunk(const VolumeChunk& c) override { return builder_->OnVolumeChunk(c); }
  MeshBuilder& builder() { return *builder_; }

 private:
  std::optional<MeshBuilder> builder_;
};

}  // namespace

// What a job keeps between its parts.
struct MeshCall::JobState {
  JobState(MeshCall* call, const VolumeRequest& r, int64_t max_labels)
      : encoder(call, r.max_chunk_bytes, /*grid_points=*/r.job.mesh.piece.has_value(),
                r.mesh_encoding,
                // A streamed job packs each slab's blocks on its meshing threads' count: one
                // thread's packing was the job's critical path.
                /*pack_threads=*/NeedsWholeMesh(r.job) ? 1 : r.job.mesh.threads),
        whole(NeedsWholeMesh(r.job)),
        streaming(&encoder),
        upload(r, max_labels) {}

  absl::Time job_start;
  ExecutionContext context;
  std::string last_phase;  // of the last progress message sent
  absl::Time last_progress = absl::InfinitePast();
  MeshEncoder encoder;
  const bool whole;  // smoothing or simplification: the whole mesh is built, then sent
  StreamingSink streaming;
  WholeSink whole_sink;
  std::unique_ptr<MeshPipeline> pipeline;
  SlabStream upload;
  bool extracted = false;  // the upload is meshed and the pipeline gone
  VolumeGeometry mesh_geometry;
  absl::Time extracted_at;
  // A preview draws slices of the volume: a copy of it, filled as it comes.
  std::optional<LabelVolume> input;
  int64_t input_slices = 0;
};

MeshCall::~MeshCall() = default;

MeshCall::MeshCall(grpc::CallbackServerContext* context, const CallEnvironment* env)
    : context_(context), env_(env), id_((*env->next_request_id)++), start_(absl::Now()) {
  ++*env_->active_calls;
  if (env_->tokens != nullptr) {
    const auto& metadata = context_->client_metadata();
    const auto it = metadata.find("authorization");
    const std::string_view value = it == metadata.end()
                                       ? std::string_view()
                                       : std::string_view(it->second.data(), it->second.size());
    absl::StatusOr<const User*> user = env_->tokens->Authenticate(value);
    if (!user.ok()) {
      env_->log->warn("request {} from {}: {}", id_, context_->peer(),
                      std::string(user.status().message()));
      FinishOnce(ToGrpcStatus(user.status()));
      return;
    }
    if (absl::Status quota = env_->quotas->Acquire(**user); !quota.ok()) {
      env_->log->warn("request {} from {} (user {}): {}", id_, context_->peer(), (*user)->name,
                      std::string(quota.message()));
      context_->AddTrailingMetadata(kRetryAfterMetadata, "1000");
      FinishOnce(ToGrpcStatus(quota));
      return;
    }
    user_ = *user;
  }
  StartNextRead();
}

void MeshCall::StartNextRead() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (finishing_) return;
    ++starting_read_;
  }
  StartRead(&incoming_);
  {
    std::lock_guard<std::mutex> lock(mu_);
    --starting_read_;
  }
  cv_.notify_all();
}

void MeshCall::FinishOnce(const grpc::Status& status) {
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (finishing_) return;
    finishing_ = true;
    if (env_->metrics != nullptr) {
      env_->metrics->RequestEnded(FromGrpcStatus(status));
      env_->metrics->BytesReceived(received_bytes_.load());
      env_->metrics->BytesSent(sent_bytes_.load());
    }
    // No read may start once Finish has been called.
    cv_.wait(lock, [&] { return starting_read_ == 0; });
  }
  Finish(status);
}

void MeshCall::OnReadDone(bool ok) {
  if (!ok) {  // the client half-closed, or the call is over
    bool job, resume;
    {
      std::lock_guard<std::mutex> lock(mu_);
      upload_ended_ = true;
      job = have_header_;
      resume = std::exchange(parked_, false);
    }
    cv_.notify_all();
    if (resume) ResumeJob();
    if (!job) {
      FinishOnce(context_->IsCancelled()
                     ? grpc::Status(grpc::StatusCode::CANCELLED, "the client cancelled the call")
                     : grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                    "the request stream ended before the volume header"));
    }
    return;
  }
  received_bytes_ += static_cast<int64_t>(incoming_.ByteSizeLong());
  bool first;
  {
    std::lock_guard<std::mutex> lock(mu_);
    first = !have_header_;
  }
  if (first) {
    absl::Status refused = Admit();
    if (!refused.ok()) {
      env_->log->warn("request {} from {}: refused: {}", id_, context_->peer(),
                      std::string(refused.message()));
      FinishOnce(ToGrpcStatus(refused));
      return;
    }
    StartNextRead();
    return;
  }
  // After the header: slabs only.
  absl::Status bad;
  if (incoming_.has_header()) {
    bad = absl::InvalidArgumentError("the volume header was sent twice");
  } else if (!incoming_.has_slab()) {
    bad = absl::InvalidArgumentError(
        "a request after the header is empty (neither a header nor a slab): send slabs, then "
        "end the stream");
  }
  bool resume = true, unpark;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!bad.ok()) {
      upload_error_ = bad;
      upload_ended_ = true;
      resume = false;
    } else {
      inbox_.push_back(std::move(*incoming_.mutable_slab()));
      if (inbox_.size() >= kInboxSlabs) {
        read_paused_ = true;
        resume = false;
      }
    }
    unpark = std::exchange(parked_, false);
  }
  cv_.notify_all();
  if (unpark) ResumeJob();
  if (resume) StartNextRead();
}

absl::Status MeshCall::Admit() {
  if (env_->draining->load()) {
    return absl::UnavailableError("the server is shutting down; try another or retry later");
  }
  if (!incoming_.has_header()) {
    return absl::InvalidArgumentError(
        incoming_.has_slab()
            ? "the first request must be the volume header, not a slab"
            : "the first request is empty (neither a header nor a slab): it must be the volume "
              "header");
  }
  absl::StatusOr<VolumeRequest> request = ParseVolumeHeader(incoming_.header());
  if (!request.ok()) return request.status();
  const VolumeGeometry& g = request->geometry;
  // A piece is what the server receives and holds.
  const std::optional<SlicePiece>& piece = request->job.mesh.piece;
  const int64_t slices = piece ? piece->end_slice - piece->first_slice : g.dims[2];
  const int64_t voxels = g.dims[0] * g.dims[1] * slices;
  if (voxels > env_->limits.max_voxels) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "the %s has %d voxels (%dx%dx%d), more than this server's --max-voxels %d",
        piece ? "piece" : "volume", voxels, g.dims[0], g.dims[1], slices, env_->limits.max_voxels));
  }
  request_ = *std::move(request);
  request_.job.mesh.threads = env_->job_threads;
  // Streaming: one slab waiting per meshing thread, no more (the server's memory is the point).
  request_.job.mesh.max_slabs_in_flight = env_->job_threads + 1;
  {
    std::lock_guard<std::mutex> lock(mu_);
    have_header_ = true;
  }
  if (env_->watchdog != nullptr) {
    registered_ = true;
    env_->watchdog->Add(this);
  }
  absl::Status submitted = env_->scheduler->Submit([this] { Job(); });
  if (!submitted.ok()) {
    if (registered_) {
      env_->watchdog->Remove(this);
      registered_ = false;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      have_header_ = false;  // no job: this side finishes
    }
    context_->AddTrailingMetadata(
        kRetryAfterMetadata,
        std::to_string(absl::ToInt64Milliseconds(env_->scheduler->RetryHint())));
    return submitted;
  }
  if (env_->metrics != nullptr) env_->metrics->JobQueued();
  env_->log->info(
      "request {} from {}{}: {}x{}x{} {} voxels, surface {} volume {}{}, queued", id_,
      context_->peer(), user_ == nullptr ? "" : " (user " + user_->name + ")", g.dims[0], g.dims[1],
      g.dims[2], LabelTypeName(request_.type), request_.job.mesh.surface, request_.job.mesh.volume,
      NeedsWholeMesh(request_.job) ? " (whole mesh: smoothing, simplification or preview)"
      : request_.job.mesh.piece
          ? absl::StrFormat(" (piece: slices %d to %d)", request_.job.mesh.piece->first_slice,
                            request_.job.mesh.piece->end_slice - 1)
          : "");
  return absl::OkStatus();
}

void MeshCall::OnWriteDone(bool ok) {
  std::optional<grpc::Status> finish;
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (!ok) {  // the stream is gone: drop the rest
      broken_ = true;
      outbox_.clear();
      outbox_bytes_ = 0;
    }
    if (!outbox_.empty()) {
      outgoing_ = std::move(outbox_.front());
      outbox_.pop_front();
      outbox_bytes_ -= outgoing_.ByteSizeLong();
      lock.unlock();
      cv_.notify_all();
      StartWrite(&outgoing_);
      return;
    }
    write_in_flight_ = false;
    finish = finish_;
  }
  cv_.notify_all();
  if (finish.has_value()) FinishOnce(*finish);
}

void MeshCall::OnCancel() {
  cancelled_ = true;
  bool resume;
  {
    std::lock_guard<std::mutex> lock(mu_);
    resume = std::exchange(parked_, false);
  }
  cv_.notify_all();
  if (resume) ResumeJob();  // it ends at once, freeing its state
}

void MeshCall::ExpireIfIdle(absl::Time now, absl::Duration timeout) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!parked_ || upload_ended_ || now - parked_at_ < timeout) return;
    parked_ = false;
    idle_expired_ = true;
  }
  ResumeJob();
}

void MeshCall::ResumeJob() {
  env_->scheduler->Resume([this] { Job(); });
}

absl::Status MeshCall::StopStatus() const {
  if (context_->deadline() <= std::chrono::system_clock::now()) {
    return absl::DeadlineExceededError("the call's deadline passed");
  }
  return absl::CancelledError("the client cancelled the call");
}

void MeshCall::OnDone() {
  if (registered_) env_->watchdog->Remove(this);
  if (user_ != nullptr) env_->quotas->Release(*user_);
  --*env_->active_calls;
  delete this;
}

absl::Status MeshCall::Send(v1::MeshResponse response) {
  const size_t size = response.ByteSizeLong();
  sent_bytes_ += static_cast<int64_t>(size);
  if (sent_bytes_ > env_->limits.max_output_bytes) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "the meshes exceed this server's --max-output-bytes %d", env_->limits.max_output_bytes));
  }
  std::unique_lock<std::mutex> lock(mu_);
  const size_t limit = kOutboxChunks * request_.max_chunk_bytes;
  cv_.wait(lock, [&] { return Stopped() || outbox_bytes_ < limit; });
  if (cancelled_) return absl::CancelledError("the client cancelled the call");
  if (broken_) return absl::UnavailableError("the response stream broke");
  if (!write_in_flight_) {
    write_in_flight_ = true;
    outgoing_ = std::move(response);
    lock.unlock();
    StartWrite(&outgoing_);
    return absl::OkStatus();
  }
  outbox_bytes_ += size;
  outbox_.push_back(std::move(response));
  return absl::OkStatus();
}

void MeshCall::FinishAfterWrites(absl::Status status) {
  const grpc::Status g = ToGrpcStatus(status);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!status.ok()) {
      outbox_.clear();
      outbox_bytes_ = 0;
    }
    if (write_in_flight_) {
      finish_ = g;  // OnWriteDone finishes once the last write is done
      return;
    }
  }
  FinishOnce(g);
}

absl::StatusOr<MeshCall::Next> MeshCall::TakeSlab(v1::Slab* slab) {
  std::unique_lock<std::mutex> lock(mu_);
  if (cancelled_) return StopStatus();
  if (!inbox_.empty()) {
    *slab = std::move(inbox_.front());
    inbox_.pop_front();
    const bool resume = read_paused_;
    read_paused_ = false;
    lock.unlock();
    if (resume) StartNextRead();
    return Next::kSlab;
  }
  if (idle_expired_) {
    const double timeout = absl::ToDoubleSeconds(env_->watchdog->timeout());
    return absl::DeadlineExceededError(absl::StrFormat(
        "the upload sent nothing for %g s (--upload-idle-timeout %g): ended", timeout, timeout));
  }
  if (!upload_error_.ok()) return upload_error_;
  if (upload_ended_) {
    // A read fails when the call is cancelled or past its deadline, too: say so, not "ended
    // early".
    if (context_->IsCancelled()) return StopStatus();
    return Next::kEnd;
  }
  // Waiting for the client starts now: while the job queued or meshed, reading paused with
  // a full inbox, and that time was the server's, not the client's.
  parked_ = true;
  parked_at_ = absl::Now();
  return Next::kPark;
}

void MeshCall::Job() {
  if (job_ == nullptr && env_->metrics != nullptr) env_->metrics->JobStarted();
  const absl::StatusOr<bool> done = RunJob();
  if (done.ok() && !*done) return;  // parked: `this` is another part's now
  absl::Status status = done.status();
  // A stop seen by the meshing code ("cancelled") says why the call stopped.
  if (cancelled_.load() && absl::IsCancelled(status)) status = StopStatus();
  const double seconds = Seconds(absl::Now() - start_);
  if (env_->metrics != nullptr) env_->metrics->JobEnded(seconds);
  if (status.ok()) {
    env_->log->info("request {} from {}: done in {:.3f} s, {} bytes in, {} bytes out", id_,
                    context_->peer(), seconds, received_bytes_.load(), sent_bytes_.load());
  } else {
    env_->log->warn("request {} from {}: {} after {:.3f} s: {}", id_, context_->peer(),
                    absl::StatusCodeToString(status.code()), seconds,
                    std::string(status.message()));
  }
  job_.reset();  // the pipeline's buffers go before the call ends
  FinishAfterWrites(status);
}

absl::Status MeshCall::StartJob() {
  job_ = std::make_unique<JobState>(this, request_, env_->limits.max_labels);
  JobState& j = *job_;
  j.job_start = absl::Now();
  j.context.set_cancel_predicate([this] { return Stopped(); });
  if (context_->deadline() != std::chrono::system_clock::time_point::max()) {
    j.context.set_deadline(absl::FromChrono(context_->deadline()));
  }
  j.context.set_progress_callback([this](std::string_view phase, double fraction) {
    JobState& j = *job_;
    const absl::Time now = absl::Now();
    if (phase == j.last_phase && now - j.last_progress < absl::Milliseconds(100) && fraction < 1)
      return;
    j.last_phase = std::string(phase);
    j.last_progress = now;
    v1::MeshResponse p;
    p.mutable_progress()->set_phase(j.last_phase);
    p.mutable_progress()->set_fraction(fraction);
    Send(std::move(p)).IgnoreError();  // a stopped call shows at the next check
  });
  MeshSink* sink = j.whole ? static_cast<MeshSink*>(&j.whole_sink) : &j.streaming;
  absl::StatusOr<std::unique_ptr<MeshPipeline>> pipeline =
      MeshPipeline::Create(request_.geometry, request_.type, request_.job.mesh, sink, &j.context);
  if (!pipeline.ok()) return pipeline.status();
  j.pipeline = *std::move(pipeline);
  if (request_.job.preview.has_value()) {
    absl::StatusOr<LabelVolume> v = LabelVolume::Create(request_.geometry, request_.type);
    if (!v.ok()) return v.status();
    j.input = *std::move(v);
  }
  const GridTransform transform(j.pipeline->mesh_geometry());
  j.streaming.set_transform(transform);
  j.encoder.set_transform(transform);
  j.whole_sink.Start(transform);
  return absl::OkStatus();
}

absl::StatusOr<bool> MeshCall::RunJob() {
  if (job_ == nullptr) {
    if (Stopped()) return absl::CancelledError("the call was cancelled before its job started");
    MMT_RETURN_IF_ERROR(StartJob());
  }
  JobState& j = *job_;
  const VolumeRequest& r = request_;
  ExecutionContext& context = j.context;
  SlabStream& upload = j.upload;
  v1::Slab slab;

  // The upload, meshed as it comes; the worker goes back whenever no slab waits.
  while (!j.extracted && !upload.complete()) {
    MMT_RETURN_IF_ERROR(context.CheckContinue());
    absl::StatusOr<Next> next = TakeSlab(&slab);
    if (!next.ok()) return next.status();
    if (*next == Next::kPark) return false;
    if (*next == Next::kEnd) {
      const absl::Status early = upload.CheckComplete();
      return early.ok() ? absl::InternalError("the upload ended early") : early;
    }
    absl::StatusOr<std::shared_ptr<const std::string>> data = upload.Accept(slab);
    if (!data.ok()) return data.status();
    const int32_t count = slab.slice_count();
    for (int32_t i = 0; i < count; ++i) {
      SliceRef slice;
      slice.data = reinterpret_cast<const uint8_t*>((*data)->data()) + i * upload.slice_bytes();
      slice.keep_alive = *data;
      if (j.input.has_value() && j.input_slices < r.geometry.dims[2]) {
        std::copy_n(slice.data, upload.slice_bytes(),
                    j.input->mutable_bytes().data() + j.input_slices++ * upload.slice_bytes());
      }
      MMT_RETURN_IF_ERROR(j.pipeline->AddSlice(slice));
    }
    if (env_->metrics != nullptr) {
      env_->metrics->Voxels(count * r.geometry.dims[0] * r.geometry.dims[1]);
    }
    context.ReportProgress("upload", upload.fraction());
  }
  if (!j.extracted) {
    MMT_RETURN_IF_ERROR(j.pipeline->Finish());
    // The sweep's buffers go before refinement, which holds the whole mesh.
    j.mesh_geometry = j.pipeline->mesh_geometry();
    j.pipeline.reset();
    j.extracted = true;
    j.extracted_at = absl::Now();
  }
  // The request stream ends after the last slice (waiting for that costs no worker either).
  absl::StatusOr<Next> after = TakeSlab(&slab);
  if (!after.ok()) return after.status();
  if (*after == Next::kPark) return false;
  if (*after == Next::kSlab) {
    const absl::Status extra = upload.Accept(slab).status();
    return extra.ok() ? absl::InvalidArgumentError("a slab after the last slice") : extra;
  }
  MMT_RETURN_IF_ERROR(context.CheckContinue());
  const VolumeGeometry mesh_geometry = j.mesh_geometry;
  const absl::Time job_start = j.job_start, extracted = j.extracted_at;
  const bool whole = j.whole;
  MeshEncoder& encoder = j.encoder;
  WholeSink& whole_sink = j.whole_sink;
  StreamingSink& streaming = j.streaming;

  MeshSummary summary;
  summary.input_path = "(uploaded)";
  summary.input_geometry = r.geometry;
  summary.label_type = r.type;
  summary.input_labels = upload.labels();
  summary.mesh_geometry = mesh_geometry;
  summary.crop = r.job.mesh.crop;
  summary.downsample = r.job.mesh.downsample;
  summary.threads = r.job.mesh.threads;
  summary.has_surface = r.job.mesh.surface;
  summary.has_volume = r.job.mesh.volume;
  summary.pure_tets = r.job.mesh.pure_tets;
  summary.excluded = r.job.mesh.exclude;
  summary.timings.push_back({"extract_s", Seconds(extracted - job_start)});
  v1::MeshResponse done;
  v1::Summary* out = done.mutable_summary();
  if (whole) {
    MeshResult result;
    result.mesh_geometry = mesh_geometry;
    result.surface = std::move(whole_sink.builder().surface());
    result.volume = std::move(whole_sink.builder().volume());
    absl::StatusOr<RefinedMeshes> refined = RefineMeshes(r.job, context, &result);
    if (!refined.ok()) return refined.status();
    summary.smoothing_limited_moves = refined->smoothing_limited_moves;
    summary.timings.push_back({"smooth_s", refined->smooth_s});
    summary.timings.push_back({"simplify_s", refined->simplify_s});
    const absl::Time measuring = absl::Now();
    if (summary.has_surface)
      summary.surface = ComputeSurfaceStatistics(result.surface, summary.threads);
    if (summary.has_volume)
      summary.volume = ComputeVolumeStatistics(result.volume, summary.threads);
    for (const SimplifyLevel& level : refined->levels) {
      SimplifiedSummary s;
      s.fraction = level.fraction;
      s.target_triangles = level.target_triangles;
      s.max_error_mm = level.max_error_mm;
      s.surface = ComputeSurfaceStatistics(level.mesh, summary.threads);
      s.shape = ComputeTriangleShape(level.mesh);
      summary.simplified.push_back(s);
      v1::LevelSummary* l = out->add_levels();
      l->set_fraction(level.fraction);
      l->set_vertices(static_cast<int64_t>(level.mesh.num_vertices()));
      l->set_triangles(static_cast<int64_t>(level.mesh.num_triangles()));
      l->set_max_collapse_error_mm(level.max_error_mm);
      l->set_target_triangles(level.target_triangles);
      l->set_min_angle_deg(s.shape.min_angle_deg);
      l->set_min_angle_p1_deg(s.shape.min_angle_p1_deg);
      l->set_min_angle_p5_deg(s.shape.min_angle_p5_deg);
      l->set_min_angle_median_deg(s.shape.min_angle_median_deg);
      l->set_max_angle_deg(s.shape.max_angle_deg);
    }
    summary.timings.push_back({"statistics_s", Seconds(absl::Now() - measuring)});
    // The FE meshes, one per level (the same as `mmt mesh --fe-volume` makes locally).
    std::vector<FeLevelMesh> fe_meshes;
    if (r.job.fe.has_value()) {
      const absl::Time meshing = absl::Now();
      FeMeshOptions fe = *r.job.fe;
      fe.threads = summary.threads;
      absl::StatusOr<std::vector<FeLevelMesh>> made =
          TetrahedralizeLevels(result.surface, refined->levels, fe, context);
      if (!made.ok()) return made.status();
      fe_meshes = *std::move(made);
      for (const FeLevelMesh& f : fe_meshes) {
        summary.fe.push_back(SummarizeFeMesh(f, summary.threads));
        const FeSummary& s = summary.fe.back();
        v1::FeMeshSummary* o = out->add_fe();
        o->set_level(f.level + 1);
        o->set_vertices(s.volume.vertices);
        o->set_tetrahedra(s.volume.tets);
        o->set_seconds(s.seconds);
        o->set_min_dihedral_deg(s.volume.min_dihedral_deg);
        o->set_min_dihedral_p1_deg(s.min_dihedral_p1_deg);
        o->set_min_dihedral_p5_deg(s.min_dihedral_p5_deg);
        o->set_max_dihedral_deg(s.volume.max_dihedral_deg);
      }
      summary.timings.push_back({"fe_s", refined->shape_s + Seconds(absl::Now() - meshing)});
    }
    if (std::optional<LabelVolume>& input = j.input; input.has_value()) {
      // As `mmt mesh --preview` draws it: the same meshes give the same bytes.
      // The surface: the extracted one, or the last simplified level.
      const absl::Time drawing = absl::Now();
      const InterfaceMesh& drawn =
          refined->levels.empty() ? result.surface : refined->levels.back().mesh;
      absl::StatusOr<std::string> png =
          RenderPreviewPng(drawn.num_triangles() > 0 ? &drawn : nullptr,
                           r.job.mesh.volume ? &result.volume : nullptr, *input, *r.job.preview);
      if (!png.ok()) return png.status();
      out->set_preview_png(*std::move(png));
      *input = LabelVolume();
      summary.timings.push_back({"preview_s", Seconds(absl::Now() - drawing)});
    }
    const absl::Time sending = absl::Now();
    // Each mesh freed once sent (the send path holds at most the outbox besides).
    if (refined->levels.empty()) {
      if (r.job.mesh.surface) MMT_RETURN_IF_ERROR(encoder.Surface(0, result.surface));
    } else {
      for (size_t i = 0; i < refined->levels.size(); ++i) {
        MMT_RETURN_IF_ERROR(encoder.Surface(static_cast<int32_t>(i + 1), refined->levels[i].mesh));
        refined->levels[i].mesh = InterfaceMesh();
      }
    }
    result.surface = InterfaceMesh();
    if (r.job.mesh.volume) MMT_RETURN_IF_ERROR(encoder.Volume(result.volume));
    result.volume = VolumeMesh();
    for (FeLevelMesh& f : fe_meshes) {
      MMT_RETURN_IF_ERROR(encoder.Volume(f.mesh, f.level + 1));
      f.mesh = VolumeMesh();
    }
    summary.timings.push_back({"send_s", Seconds(absl::Now() - sending)});
  } else {
    summary.measured = false;
    summary.surface.vertices = streaming.surface_vertices;
    summary.surface.triangles = streaming.surface_triangles;
    summary.volume = streaming.volume;
  }
  summary.timings.push_back({"total_s", Seconds(absl::Now() - job_start)});
  out->set_report_json(SummaryToJson(summary));
  out->set_surface_vertices(summary.simplified.empty()
                                ? summary.surface.vertices
                                : summary.simplified.back().surface.vertices);
  out->set_surface_triangles(summary.simplified.empty()
                                 ? summary.surface.triangles
                                 : summary.simplified.back().surface.triangles);
  out->set_volume_vertices(summary.volume.vertices);
  out->set_volume_cells(summary.volume.tets + summary.volume.pyramids + summary.volume.prisms);
  out->set_smoothing_limited_moves(summary.smoothing_limited_moves);
  for (const auto& [name, seconds] : summary.timings) {
    v1::Timing* t = out->add_timings();
    t->set_name(name);
    t->set_seconds(seconds);
  }
  out->set_response_bytes(sent_bytes_.load());
  out->set_mesh_encoding(r.mesh_encoding);
  if (env_->metrics != nullptr) {
    int64_t elements = out->volume_cells();
    for (const SimplifiedSummary& l : summary.simplified) elements += l.surface.triangles;
    if (summary.simplified.empty()) elements += summary.surface.triangles;
    env_->metrics->Elements(elements);
  }
  MMT_RETURN_IF_ERROR(Send(std::move(done)));
  return true;
}

}  // namespace mmt
