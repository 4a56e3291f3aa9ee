#include "core/render/surface_renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <thread>

#include "core/grid/label_volume.h"
#include "core/render/label_colors.h"
#include "core/vec3.h"

namespace mmt {
namespace {

constexpr int kSupersample = 2;
constexpr double kSectionShade = 0.75;  // intensity of cut regions' sections

uint32_t Pack(double r, double g, double b) {
  auto c = [](double v) {
    return static_cast<uint32_t>(std::clamp(std::lround(v), long{0}, long{255}));
  };
  return 0xff000000u | (c(r) << 16) | (c(g) << 8) | c(b);
}

uint32_t Shade(Rgb rgb, double intensity) {
  return Pack(rgb.r * intensity, rgb.g * intensity, rgb.b * intensity);
}

Camera MakeCamera() {
  const double az = 35.0 * std::numbers::pi / 180.0, el = 25.0 * std::numbers::pi / 180.0;
  Camera c;
  const Vec3 eye = {std::sin(az) * std::cos(el), -std::cos(az) * std::cos(el), std::sin(el)};
  c.forward = Scale(eye, -1.0);
  c.right = Unit(Cross(c.forward, Vec3{0, 0, 1}));
  c.up = Cross(c.right, c.forward);
  return c;
}

}  // namespace

std::array<double, 2> Camera::Project(const Vec3& p) const {
  const Vec3 d = Sub(p, target);
  return {centre_x + px_per_mm * Dot(d, right), centre_y - px_per_mm * Dot(d, up)};
}

std::vector<int32_t> DrawnLabels(const RenderMesh& mesh, const std::vector<int32_t>& labels) {
  std::vector<int32_t> out;
  for (const RegionFigures& r : mesh.regions) {
    const bool shown = labels.empty()
                           ? r.label != 0 && r.label != kOutsideLabel
                           : std::find(labels.begin(), labels.end(), r.label) != labels.end();
    if (shown) out.push_back(r.label);
  }
  return out;
}

RenderedView RenderSurfaceView(const RenderMesh& mesh, const ViewOptions& options) {
  RenderedView view;
  view.width = options.width;
  view.height = options.height;
  view.drawn_labels = DrawnLabels(mesh, options.labels);
  const auto shown = [&](int32_t label) {
    return std::binary_search(view.drawn_labels.begin(), view.drawn_labels.end(), label);
  };
  const size_t nt = mesh.triangles.size();

  // The triangles touching a drawn region, and their bounding box.
  std::vector<uint8_t> touches(nt, 0);
  Vec3 lo = {0, 0, 0}, hi = {0, 0, 0};
  bool any = false;
  for (size_t t = 0; t < nt; ++t) {
    if (!shown(mesh.labels[t][0]) && !shown(mesh.labels[t][1])) continue;
    touches[t] = 1;
    for (int32_t v : mesh.triangles[t]) {
      const Vec3& p = mesh.positions[v];
      if (!any) lo = hi = p, any = true;
      for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
    }
  }
  Camera& cam = view.camera;
  cam = MakeCamera();
  cam.target = Scale(Add(lo, hi), 0.5);
  cam.centre_x = options.width / 2.0;
  cam.centre_y = options.height / 2.0;
  double extent_r = 0, extent_u = 0;  // half extents of the box's projection, mm
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3 p = {corner & 1 ? hi[0] : lo[0], corner & 2 ? hi[1] : lo[1],
                    corner & 4 ? hi[2] : lo[2]};
    const Vec3 d = Sub(p, cam.target);
    extent_r = std::max(extent_r, std::fabs(Dot(d, cam.right)));
    extent_u = std::max(extent_u, std::fabs(Dot(d, cam.up)));
  }
  // Nothing drawn, or a single point: 1 pixel per mm.
  cam.px_per_mm = extent_r > 0 || extent_u > 0
                      ? std::min(0.46 * options.width / std::max(extent_r, 1e-9),
                                 0.46 * options.height / std::max(extent_u, 1e-9))
                      : 1.0;

  const int W = options.width * kSupersample, H = options.height * kSupersample;
  const uint32_t background = Pack(kBackground.r, kBackground.g, kBackground.b);
  std::vector<uint32_t> color(static_cast<size_t>(W) * H, background);
  std::vector<float> depth(static_cast<size_t>(W) * H, std::numeric_limits<float>::infinity());

  // Vertices in supersampled screen space: x, y, depth along `forward`, and the cut coordinate
  // (> 0 on the viewer's side of the cut plane, which is removed).
  const size_t nv = mesh.positions.size();
  std::vector<std::array<double, 4>> screen(nv);
  const int cut = options.cut_axis.value_or(-1);
  const double cut_side = cut >= 0 && cam.forward[cut] > 0 ? -1.0 : 1.0;
  const double s = cam.px_per_mm * kSupersample;
  for (size_t v = 0; v < nv; ++v) {
    const Vec3 d = Sub(mesh.positions[v], cam.target);
    screen[v] = {cam.centre_x * kSupersample + s * Dot(d, cam.right),
                 cam.centre_y * kSupersample - s * Dot(d, cam.up), Dot(d, cam.forward),
                 cut >= 0 ? cut_side * d[cut] : -1.0};
  }
  const Vec3 light =
      Unit(Add(Add(Scale(cam.forward, -1.0), Scale(cam.up, 0.6)), Scale(cam.right, -0.4)));

  // Pass 1: the colour of every drawn triangle (0 when not drawn), and how many there are.
  std::vector<uint32_t> tri_color(nt, 0);
  int64_t drawn = 0;
  for (size_t t = 0; t < nt; ++t) {
    if (!touches[t]) continue;
    const Triangle& tri = mesh.triangles[t];
    if (cut >= 0 && screen[tri[0]][3] > 0 && screen[tri[1]][3] > 0 && screen[tri[2]][3] > 0) {
      continue;
    }
    const Vec3& p0 = mesh.positions[tri[0]];
    const Vec3 n = Cross(Sub(mesh.positions[tri[1]], p0), Sub(mesh.positions[tri[2]], p0));
    const double len = Norm(n);
    if (!(len > 0)) continue;
    // Seen from the side the normal points to, the viewer is in labels[1], looking at labels[0].
    const bool normal_towards_viewer = Dot(n, cam.forward) < 0;
    const int32_t far = mesh.labels[t][normal_towards_viewer ? 0 : 1];
    const int32_t near = mesh.labels[t][normal_towards_viewer ? 1 : 0];
    const double lambert = std::fabs(Dot(n, light)) / len;
    if (shown(near)) {
      // Without a cut every ray starts outside the drawn regions and enters one through a
      // face seen from a region not drawn first: this face is hidden.
      if (cut < 0) continue;
      // The ray is inside a drawn region: it came through the cut. The region's colour, flat,
      // so the cut reads as a section.
      tri_color[t] = Shade(LabelColor(near), kSectionShade);
    } else if (shown(far)) {
      tri_color[t] = Shade(LabelColor(far), 0.3 + 0.7 * lambert);
    } else {
      continue;
    }
    ++drawn;
  }
  view.edges = drawn <= options.edge_limit;
  const double edge_px = 1.0 * kSupersample;  // edge line half-width, supersampled pixels

  // Pass 2: rasterize, nearest depth wins (ties: the earlier triangle). Bands of rows go to
  // threads; each band sees every triangle in order, so the result does not depend on them.
  auto rasterize_band = [&](int band_y0, int band_y1) {
    for (size_t t = 0; t < nt; ++t) {
      const uint32_t c = tri_color[t];
      if (c == 0) continue;
      const Triangle& tri = mesh.triangles[t];
      const auto& a = screen[tri[0]];
      const auto& b = screen[tri[1]];
      const auto& d = screen[tri[2]];
      double area = (b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]);
      if (area == 0) continue;
      const double sign = area > 0 ? 1.0 : -1.0;
      area *= sign;
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a[0], b[0], d[0]}))));
      const int x1 = std::min(W - 1, static_cast<int>(std::ceil(std::max({a[0], b[0], d[0]}))));
      const int y0 = std::max(band_y0, static_cast<int>(std::floor(std::min({a[1], b[1], d[1]}))));
      const int y1 =
          std::min(band_y1 - 1, static_cast<int>(std::ceil(std::max({a[1], b[1], d[1]}))));
      if (x0 > x1 || y0 > y1) continue;
      // Edge function of edge (p, q) at (x, y), positive inside: w = A x + B y + C.
      struct Edge {
        double A, B, C, inv_len;
      };
      auto edge = [&](const std::array<double, 4>& p, const std::array<double, 4>& q) {
        Edge e{sign * (p[1] - q[1]), sign * (q[0] - p[0]), sign * (p[0] * q[1] - p[1] * q[0]), 0};
        const double l = std::hypot(e.A, e.B);
        e.inv_len = l > 0 ? 1.0 / l : 0.0;
        return e;
      };
      const Edge e0 = edge(b, d), e1 = edge(d, a), e2 = edge(a, b);  // opposite a, b, d
      const double inv_area = 1.0 / area;
      const bool partial_cut = cut >= 0 && (a[3] > 0 || b[3] > 0 || d[3] > 0);
      const uint32_t edge_color =
          Shade({static_cast<uint8_t>((c >> 16) & 0xff), static_cast<uint8_t>((c >> 8) & 0xff),
                 static_cast<uint8_t>(c & 0xff)},
                0.45);
      for (int y = y0; y <= y1; ++y) {
        const double py = y + 0.5;
        for (int x = x0; x <= x1; ++x) {
          const double px = x + 0.5;
          const double w0 = e0.A * px + e0.B * py + e0.C;
          const double w1 = e1.A * px + e1.B * py + e1.C;
          const double w2 = e2.A * px + e2.B * py + e2.C;
          if (w0 < 0 || w1 < 0 || w2 < 0) continue;
          const double l0 = w0 * inv_area, l1 = w1 * inv_area, l2 = w2 * inv_area;
          const float z = static_cast<float>(l0 * a[2] + l1 * b[2] + l2 * d[2]);
          const size_t i = static_cast<size_t>(y) * W + x;
          if (!(z < depth[i])) continue;
          if (partial_cut && l0 * a[3] + l1 * b[3] + l2 * d[3] > 0) continue;
          depth[i] = z;
          bool on_edge = false;
          if (view.edges) {
            on_edge =
                w0 * e0.inv_len < edge_px || w1 * e1.inv_len < edge_px || w2 * e2.inv_len < edge_px;
          }
          color[i] = on_edge ? edge_color : c;
        }
      }
    }
  };
  const int threads = std::clamp(
      options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency()),
      1, 8);
  {
    std::vector<std::thread> workers;
    const int rows = (H + threads - 1) / threads;
    for (int i = 1; i < threads; ++i) {
      workers.emplace_back(rasterize_band, std::min(H, i * rows), std::min(H, (i + 1) * rows));
    }
    rasterize_band(0, std::min(H, rows));
    for (std::thread& w : workers) w.join();
  }

  // Box filter down to the output size.
  view.pixels.resize(static_cast<size_t>(options.width) * options.height);
  for (int y = 0; y < options.height; ++y) {
    for (int x = 0; x < options.width; ++x) {
      uint32_t r = 0, g = 0, b = 0;
      for (int dy = 0; dy < kSupersample; ++dy) {
        for (int dx = 0; dx < kSupersample; ++dx) {
          const uint32_t p =
              color[static_cast<size_t>(y * kSupersample + dy) * W + x * kSupersample + dx];
          r += (p >> 16) & 0xff, g += (p >> 8) & 0xff, b += p & 0xff;
        }
      }
      constexpr uint32_t n = kSupersample * kSupersample;
      view.pixels[static_cast<size_t>(y) * options.width + x] =
          0xff000000u | (((r + n / 2) / n) << 16) | (((g + n / 2) / n) << 8) | ((b + n / 2) / n);
    }
  }
  return view;
}

}  // namespace mmt
