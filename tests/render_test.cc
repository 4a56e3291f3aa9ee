// Pictures: pixels of the 3-D view and the slices, the legend's rows, the VTU reader, and the
// encoders (PNG decoded back here; SVG and PDF by independent readers in render_readers_check).
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <string>

#include "core/execution_context.h"
#include "core/grid/phantom.h"
#include "core/io/surface_writers.h"
#include "core/io/volume_writers.h"
#include "core/io/vtk_reader.h"
#include "core/mesh_pipeline.h"
#include "core/render/label_colors.h"
#include "core/render/picture.h"
#include "core/render/preview.h"
#include "core/render/render_mesh.h"
#include "core/render/slice_renderer.h"
#include "core/render/surface_renderer.h"
#include "core/vec3.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

using testing::MakeTempDir;
using testing::ReadFileBytes;
using testing::SameBytes;

MeshResult Mesh(const LabelVolume& v, bool volume) {
  MeshOptions o;
  o.threads = 2;
  o.volume = volume;
  ExecutionContext context;
  return MeshVolume(v, o, context).value();
}

// A decoded PNG: 0xffRRGGBB pixels.
struct Image {
  int width = 0, height = 0;
  std::vector<uint32_t> pixels;
  Rgb At(int x, int y) const {
    const uint32_t p = pixels[static_cast<size_t>(y) * width + x];
    return {static_cast<uint8_t>(p >> 16), static_cast<uint8_t>(p >> 8), static_cast<uint8_t>(p)};
  }
};

struct Reader {
  const std::string* data;
  size_t at = 0;
};
cairo_status_t ReadChunk(void* closure, unsigned char* out, unsigned int length) {
  Reader* r = static_cast<Reader*>(closure);
  if (r->at + length > r->data->size()) return CAIRO_STATUS_READ_ERROR;
  std::copy_n(r->data->data() + r->at, length, out);
  r->at += length;
  return CAIRO_STATUS_SUCCESS;
}

Image DecodePng(const std::string& png) {
  Reader reader{&png};
  cairo_surface_t* s = cairo_image_surface_create_from_png_stream(ReadChunk, &reader);
  Image image;
  EXPECT_EQ(cairo_surface_status(s), CAIRO_STATUS_SUCCESS);
  image.width = cairo_image_surface_get_width(s);
  image.height = cairo_image_surface_get_height(s);
  const int stride = cairo_image_surface_get_stride(s);
  const unsigned char* data = cairo_image_surface_get_data(s);
  for (int y = 0; y < image.height; ++y) {
    const uint32_t* row = reinterpret_cast<const uint32_t*>(data + static_cast<size_t>(y) * stride);
    for (int x = 0; x < image.width; ++x) image.pixels.push_back(row[x] | 0xff000000u);
  }
  cairo_surface_destroy(s);
  return image;
}

// Whether `p` is `c` shaded: p = k c (within rounding) for one k in [0.2, 1].
bool IsShadeOf(Rgb p, Rgb c) {
  const double pr = p.r, pg = p.g, pb = p.b, cr = c.r, cg = c.g, cb = c.b;
  const double k = (pr * cr + pg * cg + pb * cb) / (cr * cr + cg * cg + cb * cb);
  if (k < 0.2 || k > 1.01) return false;
  return std::fabs(pr - k * cr) <= 3 && std::fabs(pg - k * cg) <= 3 && std::fabs(pb - k * cb) <= 3;
}

TEST(RenderTest, SphereHasItsColourAtTheCentreAndBackgroundAtTheCorners) {
  const LabelVolume v = SpheresPhantom(32, 2).value();  // one sphere, label 1, in background 0
  const RenderMesh mesh = RenderMeshOfSurface(Mesh(v, false).surface);
  PictureOptions o;
  o.width = 640;
  o.height = 480;
  o.view = PictureView::k3d;
  const Picture picture = ComposePicture(mesh, &v, o).value();
  ASSERT_TRUE(picture.view_rect.has_value());
  const Image image = DecodePng(EncodePicture(picture, PictureFormat::kPng).value());
  ASSERT_EQ(image.width, 640);
  ASSERT_EQ(image.height, 480);
  const Rect& r = *picture.view_rect;
  const int cx = static_cast<int>(r.x + r.w / 2), cy = static_cast<int>(r.y + r.h / 2);
  const Rgb centre = image.At(cx, cy);
  EXPECT_TRUE(IsShadeOf(centre, LabelColor(1)))
      << int{centre.r} << "," << int{centre.g} << "," << int{centre.b};
  EXPECT_FALSE(centre == kBackground);
  for (auto [x, y] : {std::pair{0, 0}, {639, 0}, {0, 479}, {639, 479}}) {
    EXPECT_EQ(image.At(x, y), kBackground) << x << "," << y;
  }
  // The view's own corners too (inside the layout, beside the sphere).
  const RenderedView& view = picture.view;
  for (size_t i : {size_t{0}, view.pixels.size() - 1}) EXPECT_EQ(view.pixels[i], 0xffffffffu);
  EXPECT_TRUE(view.edges);  // a small mesh: edges drawn
}

TEST(RenderTest, CutShowsTheInnerSphere) {
  const LabelVolume v = SpheresPhantom(32, 3).value();  // label 1 shell around label 2
  const RenderMesh mesh = RenderMeshOfSurface(Mesh(v, false).surface);
  ViewOptions o;
  o.width = o.height = 200;
  const RenderedView whole = RenderSurfaceView(mesh, o);
  for (int axis = 0; axis < 3; ++axis) {
    o.cut_axis = axis;
    const RenderedView cut = RenderSurfaceView(mesh, o);
    const uint32_t p = cut.pixels[100 * 200 + 100];
    const Rgb c = {static_cast<uint8_t>(p >> 16), static_cast<uint8_t>(p >> 8),
                   static_cast<uint8_t>(p)};
    EXPECT_TRUE(IsShadeOf(c, LabelColor(2))) << "axis " << axis;
  }
  const uint32_t p = whole.pixels[100 * 200 + 100];
  EXPECT_TRUE(IsShadeOf(
      {static_cast<uint8_t>(p >> 16), static_cast<uint8_t>(p >> 8), static_cast<uint8_t>(p)},
      LabelColor(1)));
  // The same pixels whatever the number of rasterizing threads.
  o.cut_axis = 0;
  o.threads = 1;
  const std::vector<uint32_t> one = RenderSurfaceView(mesh, o).pixels;
  o.threads = 3;
  EXPECT_TRUE(one == RenderSurfaceView(mesh, o).pixels);
  o.threads = 0;
  // Only the inner region drawn: its colour at the centre without a cut.
  o.cut_axis.reset();
  o.labels = {2};
  const uint32_t q = RenderSurfaceView(mesh, o).pixels[100 * 200 + 100];
  EXPECT_TRUE(IsShadeOf(
      {static_cast<uint8_t>(q >> 16), static_cast<uint8_t>(q >> 8), static_cast<uint8_t>(q)},
      LabelColor(2)));
}

TEST(RenderTest, SliceLinesSitOnTheLabelBoundary) {
  const LabelVolume v = SpheresPhantom(32, 3).value();
  const RenderMesh mesh = RenderMeshOfSurface(Mesh(v, false).surface);
  PictureOptions o;
  o.width = 1000;
  o.height = 500;
  o.view = PictureView::kSlices;
  const Picture picture = ComposePicture(mesh, &v, o).value();
  ASSERT_EQ(picture.slices.size(), 3u);
  const Image image = DecodePng(EncodePicture(picture, PictureFormat::kPng).value());
  int checked_rows = 0;
  for (const SlicePanel& panel : picture.slices) {
    const Slice& s = panel.slice;
    ASSERT_FALSE(s.segments.empty());
    ASSERT_GT(panel.sx, 4.0);  // voxels several pixels wide
    // Canvas rows through voxel centres near the middle of the slice.
    for (int row = s.rows / 2 - 3; row <= s.rows / 2 + 3; ++row) {
      const int y = static_cast<int>(std::floor(panel.y0 + panel.sy * (row + 0.5)));
      // Canvas x of every label boundary along this row of voxels.
      std::vector<double> boundaries;
      for (int u = 0; u + 1 < s.columns; ++u) {
        if (s.labels[static_cast<size_t>(row) * s.columns + u] !=
            s.labels[static_cast<size_t>(row) * s.columns + u + 1]) {
          boundaries.push_back(panel.x0 + panel.sx * (u + 1));
        }
      }
      ASSERT_FALSE(boundaries.empty());
      std::vector<bool> boundary_hit(boundaries.size(), false);
      // Inside the box's faces, drawn through the outermost voxel centres.
      const int x_begin = static_cast<int>(std::ceil(panel.x0 + panel.sx));
      const int x_end = static_cast<int>(std::floor(panel.x0 + panel.sx * (s.columns - 1)));
      for (int x = x_begin; x < x_end; ++x) {
        const int u = static_cast<int>(std::floor((x + 0.5 - panel.x0) / panel.sx));
        const Rgb expected = LabelColor(s.labels[static_cast<size_t>(row) * s.columns + u]);
        const Rgb got = image.At(x, y);
        const int diff = std::abs(got.r - expected.r) + std::abs(got.g - expected.g) +
                         std::abs(got.b - expected.b);
        double nearest = 1e9;
        size_t which = 0;
        for (size_t b = 0; b < boundaries.size(); ++b) {
          if (std::fabs(x + 0.5 - boundaries[b]) < nearest) {
            nearest = std::fabs(x + 0.5 - boundaries[b]), which = b;
          }
        }
        if (diff > 30) {  // a line pixel (or the neighbouring label under its centre)
          EXPECT_LE(nearest, 1.0) << "axis " << s.axis << " row " << row << " x " << x;
          boundary_hit[which] = true;
        }
      }
      for (size_t b = 0; b < boundaries.size(); ++b) {
        EXPECT_TRUE(boundary_hit[b])
            << "axis " << s.axis << " row " << row << " boundary at " << boundaries[b];
      }
      ++checked_rows;
    }
  }
  EXPECT_EQ(checked_rows, 21);
}

TEST(RenderTest, LegendListsEveryLabel) {
  const LabelVolume v = MousePhantom(32).value();
  const LabelCounts counts = CountLabels(v.bytes().data(), v.type(), v.geometry().voxel_count());
  const MeshResult r = Mesh(v, true);
  PictureOptions o;
  for (bool volume : {false, true}) {
    const RenderMesh mesh = volume ? RenderMeshOfVolume(r.volume) : RenderMeshOfSurface(r.surface);
    const Picture p = ComposePicture(mesh, &v, o).value();
    ASSERT_EQ(p.legend.size(), counts.size());
    EXPECT_EQ(p.legend_rows_shown, static_cast<int>(counts.size()));
    EXPECT_EQ(p.count_name, volume ? "elements" : "triangles");
    for (size_t i = 0; i < counts.size(); ++i) {
      const LegendRow& row = p.legend[i];
      EXPECT_EQ(row.label, counts[i].first);
      EXPECT_EQ(row.color, LabelColor(row.label));
      // Label 0 is excluded from the volume mesh, not from the surface; not drawn in 3-D.
      EXPECT_EQ(row.in_mesh, !(volume && row.label == 0)) << row.label;
      EXPECT_EQ(row.drawn, row.label != 0);
      if (row.in_mesh) {
        EXPECT_GT(row.count, 0);
        // Within 10% of the label's voxel volume (the surface cuts the voxels' corners).
        const double voxels = counts[i].second * v.geometry().VoxelVolume();
        if (row.label != 0) {
          EXPECT_NEAR(row.volume_mm3, voxels, 0.1 * voxels + 2.0) << row.label;
        }
      }
    }
    EXPECT_EQ(p.worst.has_value(), volume);
    if (volume) {
      ASSERT_TRUE(p.worst_mark.has_value());
      const Rect& vr = *p.view_rect;
      EXPECT_GE((*p.worst_mark)[0], vr.x);
      EXPECT_LE((*p.worst_mark)[0], vr.x + vr.w);
      EXPECT_GE((*p.worst_mark)[1], vr.y);
      EXPECT_LE((*p.worst_mark)[1], vr.y + vr.h);
    }
  }
  // Colours of distinct labels differ, and none is the background, line or mark colour.
  std::set<std::tuple<int, int, int>> seen;
  for (int32_t l = 0; l < 300; ++l) {
    const Rgb c = LabelColor(l);
    EXPECT_FALSE(c == kBackground || c == kLineColor || c == kMarkColor) << l;
    if (l <= 20) {
      EXPECT_TRUE(seen.insert({c.r, c.g, c.b}).second) << l;
    }
  }
}

TEST(RenderTest, FacesFromCellsMatchTheListedFaces) {
  const LabelVolume v = MousePhantom(24).value();
  const MeshResult r = Mesh(v, true);
  const RenderMesh listed = RenderMeshOfVolume(r.volume);
  VolumeMesh cells = r.volume;
  cells.face_triangles.clear();
  cells.face_triangle_labels.clear();
  cells.face_quads.clear();
  cells.face_quad_labels.clear();
  const RenderMesh computed = RenderMeshOfVolume(cells);
  EXPECT_EQ(listed.triangles.size(), computed.triangles.size());
  // The same faces (quads may be split along the other diagonal): the same area per pair of
  // regions, excluded label 0 seen as the outside from the cells.
  auto areas = [](const RenderMesh& m) {
    std::map<std::pair<int32_t, int32_t>, double> out;
    for (size_t t = 0; t < m.triangles.size(); ++t) {
      int32_t a = m.labels[t][0], b = m.labels[t][1];
      if (a == 0) a = kOutsideLabel;
      if (b == 0) b = kOutsideLabel;
      const Vec3& p = m.positions[m.triangles[t][0]];
      out[{std::min(a, b), std::max(a, b)}] +=
          0.5 * Norm(Cross(Sub(m.positions[m.triangles[t][1]], p),
                           Sub(m.positions[m.triangles[t][2]], p)));
    }
    return out;
  };
  const auto a = areas(listed), b = areas(computed);
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [pair, area] : a) {
    ASSERT_TRUE(b.count(pair)) << pair.first << "," << pair.second;
    EXPECT_NEAR(b.at(pair), area, 1e-9 * area) << pair.first << "," << pair.second;
  }
}

TEST(RenderTest, VtuReaderReadsWhatTheWritersWrite) {
  const LabelVolume v = MousePhantom(24).value();
  const MeshResult r = Mesh(v, true);
  const std::string dir = MakeTempDir("render_vtu");
  ASSERT_TRUE(WriteInterfaceMesh(dir + "/s.vtu", r.surface).ok());
  ASSERT_TRUE(WriteVolumeMesh(dir + "/v.vtu", r.volume).ok());
  const MeshFile s = ReadMeshFile(dir + "/s.vtu").value();
  ASSERT_TRUE(s.surface.has_value());
  EXPECT_FALSE(s.volume.has_value());
  EXPECT_TRUE(SameBytes(s.surface->positions, r.surface.positions));
  EXPECT_TRUE(SameBytes(s.surface->triangles, r.surface.triangles));
  EXPECT_TRUE(SameBytes(s.surface->labels, r.surface.labels));
  const MeshFile m = ReadMeshFile(dir + "/v.vtu").value();
  ASSERT_TRUE(m.volume.has_value());
  EXPECT_TRUE(SameBytes(m.volume->positions, r.volume.positions));
  EXPECT_TRUE(SameBytes(m.volume->tets, r.volume.tets));
  EXPECT_TRUE(SameBytes(m.volume->tet_regions, r.volume.tet_regions));
  EXPECT_TRUE(SameBytes(m.volume->prisms, r.volume.prisms));
  EXPECT_TRUE(SameBytes(m.volume->pyramids, r.volume.pyramids));
  EXPECT_GT(r.volume.prisms.size(), 0u);
  // The legacy .vtk surface too.
  ASSERT_TRUE(WriteInterfaceMesh(dir + "/s.vtk", r.surface).ok());
  const MeshFile k = ReadMeshFile(dir + "/s.vtk").value();
  ASSERT_TRUE(k.surface.has_value());
  EXPECT_TRUE(SameBytes(k.surface->positions, r.surface.positions));
  EXPECT_TRUE(SameBytes(k.surface->triangles, r.surface.triangles));
  EXPECT_TRUE(SameBytes(k.surface->labels, r.surface.labels));
  // Other formats, and damaged files: refused with a message.
  ASSERT_TRUE(WriteInterfaceMesh(dir + "/s.ply", r.surface).ok());
  EXPECT_FALSE(ReadMeshFile(dir + "/s.ply").ok());
  {
    std::string vtk = ReadFileBytes(dir + "/s.vtk");
    vtk.resize(vtk.size() * 2 / 3);
    FILE* f = std::fopen((dir + "/cut.vtk").c_str(), "wb");
    std::fwrite(vtk.data(), 1, vtk.size(), f);
    std::fclose(f);
  }
  EXPECT_FALSE(ReadMeshFile(dir + "/cut.vtk").ok());
  // Cut anywhere (the header included): an error or, past the data, the mesh; never a crash.
  for (const char* name : {"/s.vtu", "/s.vtk"}) {
    const std::string whole = ReadFileBytes(dir + name);
    const std::string cut = dir + "/cut" + std::string(name).substr(2);
    for (size_t size : {size_t{0}, size_t{10}, size_t{100}, size_t{300}, size_t{700}, size_t{1500},
                        whole.size() / 7, whole.size() / 3, whole.size() - 40, whole.size() - 1}) {
      FILE* f = std::fopen(cut.c_str(), "wb");
      std::fwrite(whole.data(), 1, std::min(size, whole.size()), f);
      std::fclose(f);
      absl::StatusOr<MeshFile> m = ReadMeshFile(cut);
      if (m.ok()) {
        EXPECT_GT(size, whole.size() / 2) << name << " " << size;
      }
    }
  }
  std::string bytes = ReadFileBytes(dir + "/s.vtu");
  bytes.resize(bytes.size() / 2);
  {
    FILE* f = std::fopen((dir + "/cut.vtu").c_str(), "wb");
    std::fwrite(bytes.data(), 1, bytes.size(), f);
    std::fclose(f);
  }
  EXPECT_FALSE(ReadMeshFile(dir + "/cut.vtu").ok());
}

TEST(RenderTest, EncodingsAreDeterministicAndSized) {
  const LabelVolume v = MousePhantom(24).value();
  const MeshResult r = Mesh(v, true);
  for (PictureFormat f : {PictureFormat::kPng, PictureFormat::kSvg, PictureFormat::kPdf}) {
    PictureOptions o;
    o.width = 700;
    o.height = 400;
    o.cut_axis = 1;
    const Picture p = ComposePicture(RenderMeshOfVolume(r.volume), &v, o).value();
    const std::string a = EncodePicture(p, f).value();
    const std::string b =
        EncodePicture(ComposePicture(RenderMeshOfVolume(r.volume), &v, o).value(), f).value();
    // SVG ids count cairo surfaces made in the process: compared across runs by the CLI check.
    if (f != PictureFormat::kSvg) {
      EXPECT_EQ(a, b) << static_cast<int>(f);
    }
    EXPECT_GT(a.size(), 1000u);
    if (f == PictureFormat::kPng) {
      const Image image = DecodePng(a);
      EXPECT_EQ(image.width, 700);
      EXPECT_EQ(image.height, 400);
    }
  }
  const std::string p1 = RenderPreviewPng(&r.surface, &r.volume, v, {}).value();
  const std::string p2 = RenderPreviewPng(&r.surface, &r.volume, v, {}).value();
  EXPECT_EQ(p1, p2);
  EXPECT_EQ(DecodePng(p1).width, 1200);
}

TEST(RenderTest, RefusesWhatItCannotDraw) {
  const LabelVolume v = SpheresPhantom(16, 2).value();
  const RenderMesh mesh = RenderMeshOfSurface(Mesh(v, false).surface);
  PictureOptions o;
  o.view = PictureView::kSlices;
  EXPECT_FALSE(ComposePicture(mesh, nullptr, o).ok());
  o.view = PictureView::kBoth;
  o.width = 100;
  EXPECT_FALSE(ComposePicture(mesh, &v, o).ok());
  EXPECT_FALSE(PictureFormatOfPath("a.jpg").ok());
  // Regions that are not there: an empty view, a sane scale.
  ViewOptions vo;
  vo.labels = {99};
  const RenderedView empty = RenderSurfaceView(mesh, vo);
  EXPECT_TRUE(std::all_of(empty.pixels.begin(), empty.pixels.end(),
                          [](uint32_t p) { return p == 0xffffffffu; }));
  EXPECT_EQ(empty.camera.px_per_mm, 1.0);
  // kBoth without the volume: the 3-D view alone.
  o.width = 800;
  const Picture p = ComposePicture(mesh, nullptr, o).value();
  EXPECT_TRUE(p.view_rect.has_value());
  EXPECT_TRUE(p.slices.empty());
}

}  // namespace
}  // namespace mmt
