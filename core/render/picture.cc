#include "core/render/picture.h"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "core/io/atomic_file.h"

namespace mmt {
namespace {

constexpr double kMargin = 10.0;
constexpr double kTitleHeight = 26.0;
constexpr double kCaptionHeight = 16.0;
constexpr double kRowHeight = 17.0;
constexpr double kFontSize = 12.0;
constexpr const char* kAxisNames[3] = {"x", "y", "z"};

// Fits a w x h (mm) box into `r`, centred: canvas pixels per mm.
double Fit(const Rect& r, double w, double h) { return std::min(r.w / w, r.h / h); }

ScaleBar BarFor(const Rect& r, double px_per_mm) {
  ScaleBar b;
  b.mm = NiceLength(0.25 * r.w / px_per_mm);
  b.length_px = b.mm * px_per_mm;
  b.x = r.x + 8;
  b.y = r.y + r.h - 8;
  return b;
}

void SetColor(cairo_t* cr, Rgb c) {
  cairo_set_source_rgb(cr, c.r / 255.0, c.g / 255.0, c.b / 255.0);
}

void Text(cairo_t* cr, double x, double y, const std::string& s) {
  cairo_move_to(cr, x, y);
  cairo_show_text(cr, s.c_str());
}

std::string MmText(double mm) { return absl::StrFormat("%g mm", mm); }

void DrawBar(cairo_t* cr, const ScaleBar& b) {
  SetColor(cr, kLineColor);
  cairo_set_line_width(cr, 2.0);
  cairo_move_to(cr, b.x, b.y);
  cairo_line_to(cr, b.x + b.length_px, b.y);
  cairo_move_to(cr, b.x, b.y - 4);
  cairo_line_to(cr, b.x, b.y + 0.01);
  cairo_move_to(cr, b.x + b.length_px, b.y - 4);
  cairo_line_to(cr, b.x + b.length_px, b.y + 0.01);
  cairo_stroke(cr);
  Text(cr, b.x + b.length_px + 5, b.y + 4, MmText(b.mm));
}

void Draw(cairo_t* cr, const Picture& p) {
  SetColor(cr, kBackground);
  cairo_paint(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, kFontSize + 2);
  SetColor(cr, kLineColor);
  Text(cr, kMargin, kMargin + 12, p.title);
  cairo_set_font_size(cr, kFontSize);

  if (p.view_rect.has_value()) {
    const Rect& r = *p.view_rect;
    const int w = p.view.width, h = p.view.height;
    cairo_surface_t* img = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
    cairo_surface_flush(img);
    const int stride = cairo_image_surface_get_stride(img);
    unsigned char* data = cairo_image_surface_get_data(img);
    for (int y = 0; y < h; ++y) {
      std::copy_n(p.view.pixels.data() + static_cast<size_t>(y) * w, w,
                  reinterpret_cast<uint32_t*>(data + static_cast<size_t>(y) * stride));
    }
    cairo_surface_mark_dirty(img);
    cairo_set_source_surface(cr, img, r.x, r.y);
    cairo_paint(cr);
    cairo_surface_destroy(img);
    if (p.worst_mark.has_value()) {
      const auto [x, y] = *p.worst_mark;
      SetColor(cr, kMarkColor);
      cairo_set_line_width(cr, 2.0);
      cairo_new_sub_path(cr);
      cairo_arc(cr, x, y, 9.0, 0, 2 * std::numbers::pi);
      cairo_move_to(cr, x - 14, y);
      cairo_line_to(cr, x + 14, y);
      cairo_move_to(cr, x, y - 14);
      cairo_line_to(cr, x, y + 14);
      cairo_stroke(cr);
    }
    DrawBar(cr, p.view_bar);
  }

  for (const SlicePanel& s : p.slices) {
    const Slice& sl = s.slice;
    cairo_surface_t* img = cairo_image_surface_create(CAIRO_FORMAT_RGB24, sl.columns, sl.rows);
    cairo_surface_flush(img);
    const int stride = cairo_image_surface_get_stride(img);
    unsigned char* data = cairo_image_surface_get_data(img);
    std::map<int32_t, uint32_t> cache;
    for (int y = 0; y < sl.rows; ++y) {
      uint32_t* row = reinterpret_cast<uint32_t*>(data + static_cast<size_t>(y) * stride);
      for (int x = 0; x < sl.columns; ++x) {
        const int32_t label = sl.labels[static_cast<size_t>(y) * sl.columns + x];
        auto [it, fresh] = cache.try_emplace(label, 0);
        if (fresh) {
          const Rgb c = LabelColor(label);
          it->second = 0xff000000u | (uint32_t{c.r} << 16) | (uint32_t{c.g} << 8) | c.b;
        }
        row[x] = it->second;
      }
    }
    cairo_surface_mark_dirty(img);
    cairo_save(cr);
    cairo_translate(cr, s.x0, s.y0);
    cairo_scale(cr, s.sx, s.sy);
    cairo_set_source_surface(cr, img, 0, 0);
    cairo_pattern_set_filter(cairo_get_source(cr), CAIRO_FILTER_NEAREST);
    cairo_rectangle(cr, 0, 0, sl.columns, sl.rows);
    cairo_fill(cr);
    cairo_restore(cr);
    cairo_surface_destroy(img);
    // The intersection lines, clipped to the slice.
    cairo_save(cr);
    cairo_rectangle(cr, s.x0, s.y0, s.sx * sl.columns, s.sy * sl.rows);
    cairo_clip(cr);
    SetColor(cr, kLineColor);
    cairo_set_line_width(cr, 1.0);
    for (const auto& seg : sl.segments) {
      const auto a = s.ToCanvas(seg[0], seg[1]);
      const auto b = s.ToCanvas(seg[2], seg[3]);
      cairo_move_to(cr, a[0], a[1]);
      cairo_line_to(cr, b[0], b[1]);
    }
    cairo_stroke(cr);
    cairo_restore(cr);
    SetColor(cr, kLineColor);
    Text(cr, s.rect.x, s.rect.y + 12,
         absl::StrFormat("%s = %d (%s right, %s up)", kAxisNames[sl.axis], sl.index,
                         kAxisNames[sl.u_axis], kAxisNames[sl.v_axis]));
    ScaleBar bar = s.bar;
    DrawBar(cr, bar);
  }

  // Legend.
  const Rect& l = p.legend_rect;
  double y = l.y + 12;
  // Columns: swatch, label, count, volume (the legend is 200 to 320 wide).
  const double count_x = l.x + 22 + 0.2 * l.w, volume_x = l.x + 4 + 0.6 * l.w;
  SetColor(cr, kLineColor);
  Text(cr, l.x + 22, y, "label");
  Text(cr, count_x, y, p.count_name);
  Text(cr, volume_x, y, "volume mm³");
  y += kRowHeight;
  for (int i = 0; i < p.legend_rows_shown; ++i) {
    const LegendRow& row = p.legend[i];
    SetColor(cr, row.color);
    cairo_rectangle(cr, l.x, y - 11, 14, 14);
    cairo_fill(cr);
    SetColor(cr, kLineColor);
    Text(cr, l.x + 22, y, absl::StrFormat("%d%s", row.label, row.drawn ? "" : "*"));
    if (row.in_mesh) {
      Text(cr, count_x, y, absl::StrFormat("%d", row.count));
      Text(cr, volume_x, y, absl::StrFormat("%.1f", row.volume_mm3));
    } else {
      Text(cr, count_x, y, "not meshed");
    }
    y += kRowHeight;
  }
  if (p.legend_rows_shown < static_cast<int>(p.legend.size())) {
    Text(cr, l.x, y,
         absl::StrFormat("... and %d more labels", p.legend.size() - p.legend_rows_shown));
    y += kRowHeight;
  }
  if (p.view_rect.has_value()) {
    Text(cr, l.x, y, "* not drawn in the 3-D view");
    y += kRowHeight;
  }
  if (p.worst.has_value()) {
    y += 4;
    SetColor(cr, kMarkColor);
    cairo_set_line_width(cr, 2.0);
    cairo_new_sub_path(cr);
    cairo_arc(cr, l.x + 7, y - 4, 6, 0, 2 * std::numbers::pi);
    cairo_stroke(cr);
    SetColor(cr, kLineColor);
    Text(cr, l.x + 22, y,
         absl::StrFormat("worst element: %.2f° min dihedral", p.worst->min_dihedral_deg));
    y += kRowHeight;
    Text(cr, l.x + 22, y,
         absl::StrFormat("region %d at (%.2f, %.2f, %.2f) mm", p.worst->region,
                         p.worst->centroid[0], p.worst->centroid[1], p.worst->centroid[2]));
  }
}

cairo_status_t Append(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

}  // namespace

double NiceLength(double max_mm) {
  if (!(max_mm > 0)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(max_mm)));
  for (double f : {5.0, 2.0, 1.0}) {
    if (f * p <= max_mm) return f * p;
  }
  return p;
}

absl::StatusOr<Picture> ComposePicture(const RenderMesh& mesh, const LabelVolume* volume,
                                       const PictureOptions& o) {
  if (o.width < 320 || o.height < 240 || o.width > 4096 || o.height > 4096) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "picture size %dx%d must be from 320x240 to 4096x4096 pixels", o.width, o.height));
  }
  if (o.view == PictureView::kSlices && volume == nullptr) {
    return absl::InvalidArgumentError("slices need the label volume the mesh was made from");
  }
  if (o.cut_axis.has_value() && (*o.cut_axis < 0 || *o.cut_axis > 2)) {
    return absl::InvalidArgumentError("the cut axis must be x, y or z");
  }
  Picture p;
  p.width = o.width;
  p.height = o.height;
  p.title = o.title;
  p.count_name = mesh.volume ? "elements" : "triangles";
  p.worst = mesh.worst;
  const bool draw_3d = o.view != PictureView::kSlices;
  const bool draw_slices = o.view != PictureView::k3d && volume != nullptr;

  // Legend rows: the mesh's regions and the volume's labels.
  const std::vector<int32_t> drawn = DrawnLabels(mesh, o.labels);
  std::map<int32_t, LegendRow> rows;
  for (const RegionFigures& r : mesh.regions) {
    LegendRow& row = rows[r.label];
    row.label = r.label;
    row.count = r.count;
    row.volume_mm3 = r.volume_mm3;
    row.in_mesh = true;
    row.drawn = draw_3d && std::binary_search(drawn.begin(), drawn.end(), r.label);
  }
  if (volume != nullptr) {
    for (const auto& [label, voxels] :
         CountLabels(volume->bytes().data(), volume->type(), volume->geometry().voxel_count())) {
      rows[label].label = label;
    }
  }
  for (auto& [label, row] : rows) {
    row.color = LabelColor(label);
    if (!draw_3d) row.drawn = true;  // no 3-D view: nothing to mark
    p.legend.push_back(row);
  }

  // Layout: title on top, legend on the right, the 3-D view and/or the slices in between.
  const double legend_w = std::clamp(0.26 * o.width, 200.0, 320.0);
  const Rect content = {kMargin, kTitleHeight + kMargin, o.width - legend_w - 3 * kMargin,
                        o.height - kTitleHeight - 2 * kMargin};
  p.legend_rect = {content.x + content.w + kMargin, content.y, legend_w, content.h};
  const int fit_rows = static_cast<int>((p.legend_rect.h - 4 * kRowHeight) / kRowHeight) - 1;
  p.legend_rows_shown = static_cast<int>(p.legend.size()) <= fit_rows + 1
                            ? static_cast<int>(p.legend.size())
                            : std::max(0, fit_rows);
  Rect view_area = content, slice_area = content;
  if (draw_3d && draw_slices) {
    view_area.w = std::floor(content.w * 0.62);
    slice_area.x = view_area.x + view_area.w + kMargin;
    slice_area.w = content.w - view_area.w - kMargin;
  }
  if (draw_3d) {
    Rect r = {std::floor(view_area.x), std::floor(view_area.y), std::floor(view_area.w),
              std::floor(view_area.h)};
    ViewOptions vo;
    vo.width = static_cast<int>(r.w);
    vo.height = static_cast<int>(r.h);
    vo.labels = o.labels;
    vo.cut_axis = o.cut_axis;
    vo.edge_limit = o.edge_limit;
    p.view = RenderSurfaceView(mesh, vo);
    p.view_rect = r;
    p.view_bar = BarFor(r, p.view.camera.px_per_mm);
    if (mesh.worst.has_value()) {
      const auto xy = p.view.camera.Project(mesh.worst->centroid);
      p.worst_mark = std::array<double, 2>{r.x + xy[0], r.y + xy[1]};
    }
  }
  if (draw_slices) {
    const std::vector<Vec3> index = IndexPositions(mesh, volume->geometry());
    // Through the centre of the mesh's box (the middle of the volume for an empty mesh).
    std::array<double, 3> lo, hi;
    for (int a = 0; a < 3; ++a) lo[a] = 0, hi[a] = volume->geometry().dims[a] - 1.0;
    if (!index.empty()) {
      lo = hi = index[0];
      for (const Vec3& q : index) {
        for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], q[a]), hi[a] = std::max(hi[a], q[a]);
      }
    }
    const bool stacked = draw_3d;  // a column beside the 3-D view, else a row
    for (int axis = 0; axis < 3; ++axis) {
      const int64_t dim = volume->geometry().dims[axis];
      const int64_t k = std::clamp<int64_t>(
          static_cast<int64_t>(std::floor(0.5 * (lo[axis] + hi[axis]))), 0, dim - 1);
      SlicePanel panel;
      panel.slice = MakeSlice(*volume, mesh, index, axis, k);
      Rect r = slice_area;
      if (stacked) {
        r.h = (slice_area.h - 2 * kMargin) / 3;
        r.y = slice_area.y + axis * (r.h + kMargin);
      } else {
        r.w = (slice_area.w - 2 * kMargin) / 3;
        r.x = slice_area.x + axis * (r.w + kMargin);
      }
      panel.rect = r;
      const Slice& sl = panel.slice;
      const Rect image = {r.x, r.y + kCaptionHeight, r.w, r.h - 2 * kCaptionHeight};
      const double ppmm = Fit(image, sl.columns * sl.u_mm, sl.rows * sl.v_mm);
      panel.sx = ppmm * sl.u_mm;
      panel.sy = ppmm * sl.v_mm;
      panel.x0 = image.x + 0.5 * (image.w - panel.sx * sl.columns);
      panel.y0 = image.y + 0.5 * (image.h - panel.sy * sl.rows);
      panel.bar = BarFor({r.x, r.y, r.w, r.h + 4}, ppmm);
      p.slices.push_back(std::move(panel));
    }
  }
  return p;
}

absl::StatusOr<PictureFormat> PictureFormatOfPath(const std::string& path) {
  if (absl::EndsWithIgnoreCase(path, ".png")) return PictureFormat::kPng;
  if (absl::EndsWithIgnoreCase(path, ".svg")) return PictureFormat::kSvg;
  if (absl::EndsWithIgnoreCase(path, ".pdf")) return PictureFormat::kPdf;
  return absl::InvalidArgumentError(absl::StrFormat(
      "cannot write picture '%s': unknown format (expected .png, .svg or .pdf)", path));
}

absl::StatusOr<std::string> EncodePicture(const Picture& picture, PictureFormat format) {
  std::string out;
  cairo_surface_t* surface = nullptr;
  switch (format) {
    case PictureFormat::kPng:
      surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, picture.width, picture.height);
      break;
    case PictureFormat::kSvg:
      surface = cairo_svg_surface_create_for_stream(Append, &out, picture.width, picture.height);
      cairo_svg_surface_set_document_unit(surface, CAIRO_SVG_UNIT_PX);  // width="640px"
      break;
    case PictureFormat::kPdf:
      surface = cairo_pdf_surface_create_for_stream(Append, &out, picture.width, picture.height);
      // A fixed date: the same picture gives the same bytes.
      cairo_pdf_surface_set_metadata(surface, CAIRO_PDF_METADATA_CREATE_DATE,
                                     "2000-01-01T00:00:00Z");
      cairo_pdf_surface_set_metadata(surface, CAIRO_PDF_METADATA_CREATOR, "mmt");
      break;
  }
  cairo_t* cr = cairo_create(surface);
  Draw(cr, picture);
  cairo_status_t status = cairo_status(cr);
  cairo_destroy(cr);
  if (status == CAIRO_STATUS_SUCCESS && format == PictureFormat::kPng) {
    status = cairo_surface_write_to_png_stream(surface, Append, &out);
  }
  cairo_surface_finish(surface);
  if (status == CAIRO_STATUS_SUCCESS) status = cairo_surface_status(surface);
  cairo_surface_destroy(surface);
  if (status != CAIRO_STATUS_SUCCESS) {
    return absl::InternalError(
        absl::StrFormat("drawing the picture failed: %s", cairo_status_to_string(status)));
  }
  return out;
}

absl::Status WritePicture(const std::string& path, const Picture& picture) {
  absl::StatusOr<PictureFormat> format = PictureFormatOfPath(path);
  if (!format.ok()) return format.status();
  absl::StatusOr<std::string> bytes = EncodePicture(picture, *format);
  if (!bytes.ok()) return bytes.status();
  return WritePictureBytes(path, *bytes);
}

absl::Status WritePictureBytes(const std::string& path, const std::string& bytes) {
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    std::ofstream f(temp, std::ios::binary);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.close();
    if (!f) return absl::InternalError(absl::StrFormat("cannot write '%s'", path));
    return absl::OkStatus();
  });
}

}  // namespace mmt
