#include "core/render/preview.h"

#include "absl/strings/str_format.h"
#include "core/render/picture.h"
#include "core/render/render_mesh.h"

namespace mmt {

absl::StatusOr<std::string> RenderPreviewPng(const InterfaceMesh* surface, const VolumeMesh* volume,
                                             const LabelVolume& input,
                                             const PreviewOptions& options) {
  if (surface == nullptr && volume == nullptr) {
    return absl::InvalidArgumentError("a preview needs a surface or a volume mesh");
  }
  const bool use_volume = volume != nullptr;
  const RenderMesh mesh = use_volume ? RenderMeshOfVolume(*volume) : RenderMeshOfSurface(*surface);
  const VolumeGeometry& g = input.geometry();
  PictureOptions o;
  o.width = options.width;
  o.height = options.height;
  o.cut_axis = options.cut_axis;
  o.view = PictureView::kBoth;
  o.title = absl::StrFormat(
      "%dx%dx%d voxels of %gx%gx%g mm: %s, %d %s%s", g.dims[0], g.dims[1], g.dims[2], g.spacing[0],
      g.spacing[1], g.spacing[2], use_volume ? "volume mesh" : "surface",
      use_volume ? volume->num_cells() : surface->num_triangles(),
      use_volume ? "elements" : "triangles",
      options.cut_axis.has_value() ? absl::StrFormat(", cut along %c", "xyz"[*options.cut_axis])
                                   : std::string());
  absl::StatusOr<Picture> picture = ComposePicture(mesh, &input, o);
  if (!picture.ok()) return picture.status();
  return EncodePicture(*picture, PictureFormat::kPng);
}

}  // namespace mmt
