// One Mesh call: the reactor on gRPC's threads (reads, writes, one of each in flight) and the
// job on a worker (slices into the core, meshes out as bounded blocks). The job runs in parts:
// it meshes the slabs received, and when none is waiting it gives its worker back ("parks")
// until the next message arrives, the call is cancelled or the upload idles out; a client that
// uploads slowly, or not at all, holds no worker while it does.
#ifndef MMT_SERVER_MESH_CALL_H_
#define MMT_SERVER_MESH_CALL_H_

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "mmt/v1/mesh_service.grpc.pb.h"
#include "proto/mesh_messages.h"
#include "proto/request_messages.h"
#include "server/access_control.h"
#include "server/job_scheduler.h"
#include "server/service_metrics.h"
#include "server/upload_watchdog.h"
#include "spdlog/logger.h"

namespace mmt {

// Per-request limits; a breach names the flag.
struct CallLimits {
  int64_t max_voxels = int64_t{1} << 31;
  int64_t max_labels = 65536;
  int64_t max_output_bytes = int64_t{16} << 30;
};

// What every call shares: where jobs run and how.
struct CallEnvironment {
  JobScheduler* scheduler = nullptr;
  CallLimits limits;
  int job_threads = 1;  // meshing threads per job
  std::shared_ptr<spdlog::logger> log;
  std::atomic<uint64_t>* next_request_id = nullptr;
  std::atomic<int>* active_calls = nullptr;  // MeshCalls alive
  std::atomic<bool>* draining = nullptr;     // new calls are refused
  const TokenTable* tokens = nullptr;        // null: no authentication
  UserQuotas* quotas = nullptr;
  ServiceMetrics* metrics = nullptr;   // null: none
  UploadWatchdog* watchdog = nullptr;  // ends idle uploads; null: none
};

class MeshCall final : public grpc::ServerBidiReactor<v1::MeshRequest, v1::MeshResponse>,
                       public ResponseWriter,
                       public UploadWatchdog::Watched {
 public:
  MeshCall(grpc::CallbackServerContext* context, const CallEnvironment* env);
  ~MeshCall();

  // gRPC's side.
  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

  // The job's side: queues a response, waiting while too much is queued already.
  absl::Status Send(v1::MeshResponse response) override;

  // The watchdog's side: a parked job whose client has sent nothing for `timeout` ends.
  void ExpireIfIdle(absl::Time now, absl::Duration timeout) override;

 private:
  struct JobState;
  // One part of the job, on a worker. Finishes the call at the end, after which nothing may
  // touch `this` but gRPC (which deletes it in OnDone); after parking, nothing either (another
  // part may already run).
  void Job();
  // OK(true) when the job is done, OK(false) when it parked; the job's error otherwise.
  absl::StatusOr<bool> RunJob();
  absl::Status StartJob();
  // The next slab from the client, without waiting: kSlab, kEnd (the upload has ended) or
  // kPark (none yet: the job is parked, and resumed when one comes).
  enum class Next { kSlab, kEnd, kPark };
  absl::StatusOr<Next> TakeSlab(v1::Slab* slab);
  // Unparks the job onto a worker; call with `resume` from under mu_ (parked_ cleared).
  void ResumeJob();
  // Why the job stops when the call has: the deadline passed, or the client cancelled.
  absl::Status StopStatus() const;
  // Parses and checks the header, then queues the job; the refusal otherwise.
  absl::Status Admit();
  // Finishes with `status` once every queued response is written (at once for an error).
  void FinishAfterWrites(absl::Status status);
  // Finish, once; waits for a read being started (none may start after Finish).
  void FinishOnce(const grpc::Status& status);
  void StartNextRead();  // outside the lock; not once finishing
  bool Stopped() const { return cancelled_.load() || broken_.load(); }

  grpc::CallbackServerContext* const context_;
  const CallEnvironment* const env_;
  const uint64_t id_;
  const User* user_ = nullptr;  // authenticated, holding a slot of their quota
  const absl::Time start_;
  VolumeRequest request_;  // parsed from the header
  v1::MeshRequest incoming_;
  v1::MeshResponse outgoing_;
  std::atomic<bool> cancelled_{false}, broken_{false};
  std::atomic<int64_t> sent_bytes_{0};      // written by the job
  std::atomic<int64_t> received_bytes_{0};  // written by the reactor
  std::unique_ptr<JobState> job_;           // the job's state between its parts, on workers only
  bool registered_ = false;                 // with the watchdog; set before the job is submitted

  std::mutex mu_;
  std::condition_variable cv_;
  // Under mu_.
  bool have_header_ = false;
  bool upload_ended_ = false;
  bool read_paused_ = false;   // the inbox is full: the next read waits for the job
  bool parked_ = false;        // the job waits for input without a worker; unparking resumes it
  bool idle_expired_ = false;  // the watchdog ended the upload
  absl::Time parked_at_;       // when the job last parked: the client's idle time runs from it
  absl::Status upload_error_;  // a malformed message after the header
  std::deque<v1::Slab> inbox_;
  std::deque<v1::MeshResponse> outbox_;
  size_t outbox_bytes_ = 0;
  bool write_in_flight_ = false;
  std::optional<grpc::Status> finish_;  // the job's end, for OnWriteDone to finish with
  bool finishing_ = false;
  int starting_read_ = 0;
};

}  // namespace mmt

#endif  // MMT_SERVER_MESH_CALL_H_
