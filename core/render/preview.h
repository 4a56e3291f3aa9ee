// The preview picture of a meshing run: what `mmt mesh --preview` writes and the service
// returns (Summary.preview_png), the same bytes from the same meshes.
#ifndef MMT_CORE_RENDER_PREVIEW_H_
#define MMT_CORE_RENDER_PREVIEW_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt {

struct PreviewOptions {
  int width = 1200, height = 800;  // pixels
  std::optional<int> cut_axis;     // 0 x, 1 y, 2 z
};

// A PNG: the 3-D view of the volume mesh when one was made (its worst element marked), else of
// the surface (the callers pass the one written: the extracted surface or the last simplified
// level), beside three slices of `input` with the mesh's lines, a legend and scale bars.
absl::StatusOr<std::string> RenderPreviewPng(const InterfaceMesh* surface, const VolumeMesh* volume,
                                             const LabelVolume& input,
                                             const PreviewOptions& options);

}  // namespace mmt

#endif  // MMT_CORE_RENDER_PREVIEW_H_
