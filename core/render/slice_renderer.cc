#include "core/render/slice_renderer.h"

#include <cmath>

namespace mmt {
namespace {

// Inverse of a row-major 3x3 matrix (non-singular, checked by ValidateGeometry).
std::array<double, 9> Inverse(const std::array<double, 9>& m) {
  const double a = m[0], b = m[1], c = m[2], d = m[3], e = m[4], f = m[5], g = m[6], h = m[7],
               i = m[8];
  const double det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g);
  const double s = 1.0 / det;
  return {(e * i - f * h) * s, (c * h - b * i) * s, (b * f - c * e) * s,
          (f * g - d * i) * s, (a * i - c * g) * s, (c * d - a * f) * s,
          (d * h - e * g) * s, (b * g - a * h) * s, (a * e - b * d) * s};
}

}  // namespace

std::vector<Vec3> IndexPositions(const RenderMesh& mesh, const VolumeGeometry& g) {
  const std::array<double, 9> inv = Inverse(g.direction);
  std::vector<Vec3> out(mesh.positions.size());
  for (size_t v = 0; v < out.size(); ++v) {
    const Vec3& p = mesh.positions[v];
    const double d[3] = {p[0] - g.origin[0], p[1] - g.origin[1], p[2] - g.origin[2]};
    for (int a = 0; a < 3; ++a) {
      out[v][a] =
          (inv[3 * a] * d[0] + inv[3 * a + 1] * d[1] + inv[3 * a + 2] * d[2]) / g.spacing[a];
    }
  }
  return out;
}

Slice MakeSlice(const LabelVolume& volume, const RenderMesh& mesh,
                const std::vector<Vec3>& index_positions, int axis, int64_t index) {
  const VolumeGeometry& g = volume.geometry();
  Slice s;
  s.axis = axis;
  s.index = index;
  s.u_axis = axis == 0 ? 1 : 0;
  s.v_axis = axis == 2 ? 1 : 2;
  s.columns = static_cast<int>(g.dims[s.u_axis]);
  s.rows = static_cast<int>(g.dims[s.v_axis]);
  s.u_mm = g.spacing[s.u_axis];
  s.v_mm = g.spacing[s.v_axis];
  s.labels.resize(static_cast<size_t>(s.columns) * s.rows);
  for (int r = 0; r < s.rows; ++r) {
    const int64_t v = s.rows - 1 - r;
    for (int u = 0; u < s.columns; ++u) {
      std::array<int64_t, 3> ijk;
      ijk[axis] = index;
      ijk[s.u_axis] = u;
      ijk[s.v_axis] = v;
      s.labels[static_cast<size_t>(r) * s.columns + u] = volume.Get(ijk[0], ijk[1], ijk[2]);
    }
  }
  // Slice coordinates of an index-space point: x = u + 0.5, y = rows - (v + 0.5).
  const double plane = static_cast<double>(index) + kSliceOffset;
  auto to_slice = [&](const Vec3& p) -> std::array<double, 2> {
    return {p[s.u_axis] + 0.5, s.rows - (p[s.v_axis] + 0.5)};
  };
  for (const Triangle& t : mesh.triangles) {
    const Vec3* p[3] = {&index_positions[t[0]], &index_positions[t[1]], &index_positions[t[2]]};
    const double h[3] = {(*p[0])[axis] - plane, (*p[1])[axis] - plane, (*p[2])[axis] - plane};
    const bool above[3] = {h[0] >= 0, h[1] >= 0, h[2] >= 0};
    if (above[0] == above[1] && above[1] == above[2]) continue;
    // The two edges whose ends lie on different sides.
    std::array<double, 2> ends[2];
    int n = 0;
    for (int e = 0; e < 3 && n < 2; ++e) {
      const int i = e, j = (e + 1) % 3;
      if (above[i] == above[j]) continue;
      const double f = h[i] / (h[i] - h[j]);
      const Vec3 q = {(*p[i])[0] + f * ((*p[j])[0] - (*p[i])[0]),
                      (*p[i])[1] + f * ((*p[j])[1] - (*p[i])[1]),
                      (*p[i])[2] + f * ((*p[j])[2] - (*p[i])[2])};
      ends[n++] = to_slice(q);
    }
    if (n == 2) s.segments.push_back({ends[0][0], ends[0][1], ends[1][0], ends[1][1]});
  }
  return s;
}

}  // namespace mmt
