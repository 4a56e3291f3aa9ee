// One volume meshed on several servers at once: z-pieces (core/sweep/piece_stitching.h), one per
// server, meshed concurrently and joined by grid point into the meshes a single server (or a
// local run) makes, byte for byte.
#ifndef MMT_CLIENT_SCALE_OUT_H_
#define MMT_CLIENT_SCALE_OUT_H_

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <grpcpp/channel.h>

#include "absl/status/statusor.h"
#include "client/remote_mesh.h"
#include "core/grid/label_volume.h"
#include "core/mesh_job.h"

namespace mmt {

// HOST of "HOST:PORT", "[V6]:PORT" or "dns:///HOST:PORT" (brackets and scheme dropped).
std::string HostOfTarget(const std::string& host_port);

// The addresses HOST:PORT resolves to, as gRPC targets ("ipv4:10.0.0.7:50051",
// "ipv6:[fd00::7]:50051"), sorted, without repeats. NotFound when it resolves to none.
absl::StatusOr<std::vector<std::string>> ResolveServers(const std::string& host_port);

// Meshes `volume` on `servers` (HOST:PORT targets, at least one): the client crops and
// downsamples as `job` asks, splits the result into as many z-pieces as servers (fewer when the
// volume has fewer cube layers), sends piece i to servers[i] with options.server's other
// settings, joins the pieces and then smooths and simplifies locally, on job.mesh.threads.
// One piece failing cancels the others; the error names its server. `progress` gets the
// pieces' mean progress per phase, then the local phases. `channels`: one per server to use
// instead of new ones (tests).
absl::StatusOr<RemoteMeshes> MeshAcrossServers(
    const LabelVolume& volume, const MeshJobOptions& job, const RemoteOptions& options,
    const std::vector<std::string>& servers,
    const std::function<void(std::string_view, double)>& progress,
    const std::function<void(const std::string&)>& note,
    std::vector<std::shared_ptr<grpc::Channel>> channels = {});

}  // namespace mmt

#endif  // MMT_CLIENT_SCALE_OUT_H_
