// Meshing on an mmt-server: the volume goes up in compressed slabs, the meshes come back and
// are rebuilt exactly as a local run makes them.
#ifndef MMT_CLIENT_REMOTE_MESH_H_
#define MMT_CLIENT_REMOTE_MESH_H_

#include <grpcpp/channel.h>

#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "core/fe/fe_stage.h"
#include "core/grid/label_volume.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "mmt/v1/mesh_service.pb.h"
#include "proto/request_messages.h"

namespace grpc {
class ClientContext;
}

namespace mmt {

// Calls that stop together: Cancel() cancels the calls in flight and refuses later attempts
// (the other pieces of a scale-out run, once one has failed). Thread-safe.
class CallGroup {
 public:
  void Cancel();
  bool cancelled() const;
  // A call joins before it starts (false: the group is cancelled) and leaves before it ends.
  bool Join(grpc::ClientContext* context);
  void Leave(grpc::ClientContext* context);

 private:
  mutable std::mutex mu_;
  bool cancelled_ = false;
  std::set<grpc::ClientContext*> calls_;
};

struct RemoteOptions {
  std::string server;        // host:port
  double deadline_s = 0;     // for the whole run, retries included; 0: none
  int retries = 4;           // after UNAVAILABLE, or RESOURCE_EXHAUSTED from a full server
  v1::Codec codec = v1::CODEC_ZSTD;
  uint32_t chunk_bytes = kDefaultChunkBytes;   // largest response message wanted
  size_t slab_bytes = 1 << 20;                 // uncompressed labels per request message, about
  // TLS: on with `tls`; the CA that signed the server (empty: the system's roots); a client
  // certificate and key when the server asks for one. PEM contents, not paths.
  bool tls = false;
  std::string tls_ca, tls_cert, tls_key;
  std::string token;  // sent as "authorization: Bearer TOKEN" when not empty
  // The name the server's certificate must carry when `server` is one of its addresses
  // (scale-out over a name's addresses); empty: the host in `server`.
  std::string tls_target_name;
  std::shared_ptr<CallGroup> group;  // null: the call stands alone
  // Of the response's mesh blocks (the files are the same either way).
  v1::MeshEncoding mesh_encoding = v1::MESH_ENCODING_COMPACT;
  // Threads decoding compact blocks as they come; 0: one per core (scale-out shares the cores
  // among its concurrent calls).
  int decoders = 0;
};

struct RemoteMeshes {
  MeshResult result;        // the extracted (and smoothed) surface, the volume
  RefinedMeshes refined;    // simplified levels, moves limited, the server's timings
  // With job.fe (one call, not a scale-out run): the server's FE meshes, one per level, with
  // its tetrahedralization times.
  std::vector<FeLevelMesh> fe;
  std::vector<std::pair<std::string, double>> server_timings;
  std::string server_report;  // the server's JSON report
  int attempts = 1;
  // Of the successful call: the messages' encoded sizes, each way; the server's block encoding.
  int64_t sent_bytes = 0, received_bytes = 0;
  v1::MeshEncoding mesh_encoding = v1::MESH_ENCODING_PLAIN;
  std::string preview_png;  // when job.preview was asked for and the server drew it
};

// A channel to options.server with its TLS settings.
std::shared_ptr<grpc::Channel> MakeChannel(const RemoteOptions& options);

// `progress(phase, fraction)` gets the server's progress (and "upload"); `note` a line per
// retry. Errors: the server's status, with "server HOST: " in front. With job.mesh.piece, only
// the piece's slices go up and the meshes come back with their grid points.
// `channel`: to use instead of one to options.server (an in-process channel, in tests).
absl::StatusOr<RemoteMeshes> MeshRemotely(const LabelVolume& volume, const MeshJobOptions& job,
                                          const RemoteOptions& options,
                                          const std::function<void(std::string_view, double)>& progress,
                                          const std::function<void(const std::string&)>& note,
                                          std::shared_ptr<grpc::Channel> channel = nullptr);

}  // namespace mmt

#endif  // MMT_CLIENT_REMOTE_MESH_H_
