#include "client/phantom_command.h"

#include <cstdio>

#include "absl/strings/str_format.h"
#include "core/grid/phantom.h"
#include "core/io/image_io.h"
#include "spdlog/spdlog.h"

namespace mmt {

int RunPhantomCommand(const PhantomCommandOptions& o) {
  absl::StatusOr<LabelVolume> volume;
  if (o.kind == "mouse") {
    volume = MousePhantom(o.size > 0 ? o.size : 128);
  } else if (o.kind == "spheres") {
    volume = SpheresPhantom(o.size > 0 ? o.size : 64, o.labels > 0 ? o.labels : 4);
  } else if (o.kind == "random") {
    volume = RandomPhantom(o.size > 0 ? o.size : 32, o.labels > 0 ? o.labels : 4, o.seed);
  } else {
    volume = absl::InvalidArgumentError(
        absl::StrFormat("unknown phantom '%s' (expected mouse, spheres or random)", o.kind));
  }
  if (!volume.ok()) {
    spdlog::error("{}", std::string(volume.status().message()));
    return 1;
  }
  if (absl::Status s = WriteLabelVolume(o.output, *volume); !s.ok()) {
    spdlog::error("{}", std::string(s.message()));
    return 1;
  }
  if (!o.quiet) {
    const VolumeGeometry& g = volume->geometry();
    std::printf("wrote %s phantom %s: %ldx%ldx%ld %s voxels, spacing %gx%gx%g mm\n",
                o.kind.c_str(), o.output.c_str(), static_cast<long>(g.dims[0]),
                static_cast<long>(g.dims[1]), static_cast<long>(g.dims[2]),
                std::string(LabelTypeName(volume->type())).c_str(), g.spacing[0], g.spacing[1],
                g.spacing[2]);
  }
  return 0;
}

}  // namespace mmt
