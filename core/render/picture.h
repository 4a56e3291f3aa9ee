// A picture of a mesh: the 3-D view and/or three orthogonal slices with the mesh's lines, a
// legend and scale bars; laid out here, drawn with cairo to PNG, SVG or PDF.
#ifndef MMT_CORE_RENDER_PICTURE_H_
#define MMT_CORE_RENDER_PICTURE_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"
#include "core/render/label_colors.h"
#include "core/render/render_mesh.h"
#include "core/render/slice_renderer.h"
#include "core/render/surface_renderer.h"

namespace mmt {

enum class PictureView { k3d, kSlices, kBoth };
enum class PictureFormat { kPng, kSvg, kPdf };

struct PictureOptions {
  // Pixels (PNG, SVG) or points (PDF), from 320 x 240 to 4096 x 4096 (the 3-D view's buffers
  // take 32 bytes per pixel).
  int width = 1200, height = 800;
  // kSlices and kBoth need the label volume; kBoth without it draws the 3-D view alone.
  PictureView view = PictureView::kBoth;
  std::vector<int32_t> labels;  // regions drawn in the 3-D view; empty: all but 0
  std::optional<int> cut_axis;  // see ViewOptions
  int64_t edge_limit = 30000;   // see ViewOptions
  std::string title;            // top line, e.g. the mesh's file name
};

struct Rect {
  double x = 0, y = 0, w = 0, h = 0;
};

struct LegendRow {
  int32_t label = 0;
  Rgb color;
  int64_t count = 0;  // triangles or elements of the region; 0 if not in the mesh
  double volume_mm3 = 0.0;
  bool in_mesh = false;  // a region of the mesh (else only a label of the volume)
  bool drawn = false;    // drawn in the 3-D view
};

// A scale bar: `mm` millimetres drawn `length_px` long from (x, y) rightwards.
struct ScaleBar {
  double x = 0, y = 0, length_px = 0, mm = 0;
};

struct SlicePanel {
  Rect rect;  // the panel
  Slice slice;
  double x0 = 0, y0 = 0;  // canvas position of slice coordinate (0, 0)
  double sx = 1, sy = 1;  // canvas pixels per slice coordinate unit (voxel)
  ScaleBar bar;
  std::array<double, 2> ToCanvas(double x, double y) const { return {x0 + sx * x, y0 + sy * y}; }
};

// Everything drawn, with its place on the canvas (pixels, origin top left).
struct Picture {
  int width = 0, height = 0;
  std::string title;
  std::optional<Rect> view_rect;  // the 3-D view, when drawn
  RenderedView view;
  ScaleBar view_bar;
  std::optional<std::array<double, 2>> worst_mark;  // canvas position of the worst element
  std::vector<SlicePanel> slices;                   // x, y, z when drawn
  Rect legend_rect;
  std::string count_name;         // "triangles" or "elements"
  std::vector<LegendRow> legend;  // every region of the mesh and label of the volume, by label
  int legend_rows_shown = 0;      // rows that fit; the rest are summarised in one line
  std::optional<WorstElement> worst;
};

// Lays out and renders (the 3-D view, the slices' labels and lines); `volume` may be null.
absl::StatusOr<Picture> ComposePicture(const RenderMesh& mesh, const LabelVolume* volume,
                                       const PictureOptions& options);

// By extension: .png, .svg, .pdf.
absl::StatusOr<PictureFormat> PictureFormatOfPath(const std::string& path);
// The file's bytes; deterministic for a picture.
absl::StatusOr<std::string> EncodePicture(const Picture& picture, PictureFormat format);
// Encoded by the path's extension and written atomically.
absl::Status WritePicture(const std::string& path, const Picture& picture);
// Encoded bytes to a file, atomically.
absl::Status WritePictureBytes(const std::string& path, const std::string& bytes);

// The length of a scale bar: 1, 2 or 5 times a power of ten, at most `max_mm`.
double NiceLength(double max_mm);

}  // namespace mmt

#endif  // MMT_CORE_RENDER_PICTURE_H_
