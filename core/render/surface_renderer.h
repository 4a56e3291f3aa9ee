// The 3-D view: a software depth-buffer rasterizer of a mesh's faces, flat-shaded, one colour
// per label, orthographic, no display or GPU.
#ifndef MMT_CORE_RENDER_SURFACE_RENDERER_H_
#define MMT_CORE_RENDER_SURFACE_RENDERER_H_

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "core/render/render_mesh.h"

namespace mmt {

struct ViewOptions {
  int width = 800, height = 800;  // pixels
  // Regions drawn; empty: every label but 0 (background) and kOutsideLabel.
  std::vector<int32_t> labels;
  // Axis (0 x, 1 y, 2 z) along which the half of the drawn regions nearer the viewer is cut
  // away (at the middle of their bounding box), or none.
  std::optional<int> cut_axis;
  // Triangle edges are drawn when at most this many triangles face the picture.
  int64_t edge_limit = 30000;
  int threads = 0;  // rasterizing threads (0: the cores, up to 8); the picture is the same
};

// An orthographic camera: pixel (x, y) = centre + px_per_mm * (dot(p, right), -dot(p, up)).
// The viewer looks along `forward` from above the front (-y) and right (+x), z up.
struct Camera {
  Vec3 forward, right, up;  // orthonormal, right-handed: right x up = -forward
  Vec3 target;              // mm, drawn at the image centre
  double px_per_mm = 1.0;
  double centre_x = 0.0, centre_y = 0.0;  // pixels
  std::array<double, 2> Project(const Vec3& p) const;
};

struct RenderedView {
  int width = 0, height = 0;
  std::vector<uint32_t> pixels;  // 0xffRRGGBB, row-major, top row first
  Camera camera;
  bool edges = false;                 // whether triangle edges were drawn
  std::vector<int32_t> drawn_labels;  // the regions drawn, sorted
};

// Renders the drawn regions' surfaces fitted to the image. A face seen from a region not drawn
// is painted with the colour of the drawn region behind it, shaded by its angle to the light;
// a face seen from inside a drawn region (the ray came through the cut) with that region's
// colour, flat and a little darker, so a cut region shows as a section. Without a cut the
// nearest such face is the first surface the ray enters. Pixels showing nothing are
// kBackground. Supersampled 2x2.
// Deterministic: a pure function of the mesh and the options.
RenderedView RenderSurfaceView(const RenderMesh& mesh, const ViewOptions& options);

// Labels shown by `options.labels` among the mesh's regions.
std::vector<int32_t> DrawnLabels(const RenderMesh& mesh, const std::vector<int32_t>& labels);

}  // namespace mmt

#endif  // MMT_CORE_RENDER_SURFACE_RENDERER_H_
