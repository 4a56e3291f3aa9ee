#include "tests/volume_support.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_format.h"
#include "core/measure/mesh_statistics.h"
#include "core/measure/volume_statistics.h"
#include "core/vec3.h"

namespace mmt::testing {
namespace {


// The faces of a cell as outward cycles (this library's cell conventions).
std::vector<std::vector<int32_t>> CellFaces(const int32_t* v, int n) {
  switch (n) {
    case 4:
      return {{v[0], v[2], v[1]}, {v[0], v[1], v[3]}, {v[1], v[2], v[3]}, {v[0], v[3], v[2]}};
    case 5:
      return {{v[0], v[3], v[2], v[1]}, {v[0], v[1], v[4]}, {v[1], v[2], v[4]},
              {v[2], v[3], v[4]}, {v[3], v[0], v[4]}};
    default:
      return {{v[0], v[2], v[1]}, {v[3], v[4], v[5]}, {v[0], v[1], v[4], v[3]},
              {v[1], v[2], v[5], v[4]}, {v[2], v[0], v[3], v[5]}};
  }
}

// The cell as positively oriented tetrahedra.
std::vector<std::array<int32_t, 4>> CellTets(const int32_t* v, int n) {
  switch (n) {
    case 4:
      return {{v[0], v[1], v[2], v[3]}};
    case 5:
      return {{v[0], v[1], v[2], v[4]}, {v[0], v[2], v[3], v[4]}};
    default:
      return {{v[0], v[1], v[2], v[3]}, {v[1], v[2], v[3], v[4]}, {v[2], v[3], v[4], v[5]}};
  }
}

template <typename F>
void ForEachCell(const VolumeMesh& m, F f) {
  for (size_t c = 0; c < m.tets.size(); ++c) f(m.tets[c].data(), 4, m.tet_regions[c]);
  for (size_t c = 0; c < m.pyramids.size(); ++c) f(m.pyramids[c].data(), 5, m.pyramid_regions[c]);
  for (size_t c = 0; c < m.prisms.size(); ++c) f(m.prisms[c].data(), 6, m.prism_regions[c]);
}

std::vector<int32_t> Sorted(std::vector<int32_t> v) {
  std::sort(v.begin(), v.end());
  return v;
}

// The cycle rotated to start at its smallest vertex (equal cycles compare equal).
std::vector<int32_t> Canonical(std::vector<int32_t> c) {
  std::rotate(c.begin(), std::min_element(c.begin(), c.end()), c.end());
  return c;
}

std::vector<int32_t> Reversed(std::vector<int32_t> c) {
  std::reverse(c.begin(), c.end());
  return Canonical(c);
}

}  // namespace

double Tet6(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Vec3 u = Sub(b, a), v = Sub(c, a), w = Sub(d, a);
  return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
         u[2] * (v[0] * w[1] - v[1] * w[0]);
}

double CellVolume(const VolumeMesh& m) {
  double total = 0;
  ForEachCell(m, [&](const int32_t* v, int n, int32_t) {
    for (const auto& t : CellTets(v, n)) {
      total += Tet6(m.positions[t[0]], m.positions[t[1]], m.positions[t[2]], m.positions[t[3]]) / 6;
    }
  });
  return total;
}

std::string CheckConformity(const VolumeMesh& m, const VolumeGeometry& g, const LabelSet& excluded) {
  std::string error;
  // Positive orientation.
  ForEachCell(m, [&](const int32_t* v, int n, int32_t region) {
    if (!error.empty()) return;
    for (const auto& t : CellTets(v, n)) {
      const Vec3 &a = m.positions[t[0]], &b = m.positions[t[1]], &c = m.positions[t[2]],
                 &d = m.positions[t[3]];
      const double scale = std::pow(std::abs(Sub(b, a)[0]) + std::abs(Sub(b, a)[1]) +
                                        std::abs(Sub(b, a)[2]) + std::abs(Sub(d, a)[0]) +
                                        std::abs(Sub(d, a)[1]) + std::abs(Sub(d, a)[2]),
                                    3);
      if (!(Tet6(a, b, c, d) > 1e-12 * scale)) {
        error = absl::StrFormat("a %d-vertex cell of region %d is not positively oriented", n, region);
        return;
      }
    }
    if (excluded.Contains(region)) error = absl::StrFormat("a cell of excluded region %d", region);
  });
  if (!error.empty()) return error;
  // Faces: sorted vertex set -> the outward cycles seen.
  std::map<std::vector<int32_t>, std::vector<std::vector<int32_t>>> faces;
  ForEachCell(m, [&](const int32_t* v, int n, int32_t) {
    for (auto& f : CellFaces(v, n)) faces[Sorted(f)].push_back(Canonical(f));
  });
  std::set<std::vector<int32_t>> listed;
  std::map<std::vector<int32_t>, LabelPair> listed_labels;
  for (size_t t = 0; t < m.face_triangles.size(); ++t) {
    const auto& f = m.face_triangles[t];
    listed.insert(Sorted({f[0], f[1], f[2]}));
    listed_labels[Sorted({f[0], f[1], f[2]})] = m.face_triangle_labels[t];
  }
  for (size_t q = 0; q < m.face_quads.size(); ++q) {
    const auto& f = m.face_quads[q];
    listed.insert(Sorted({f[0], f[1], f[2], f[3]}));
    listed_labels[Sorted({f[0], f[1], f[2], f[3]})] = m.face_quad_labels[q];
  }
  auto on_box = [&](const std::vector<int32_t>& f) {
    for (int a = 0; a < 3; ++a) {
      for (int32_t side : {0, static_cast<int32_t>(12 * (g.dims[a] - 1))}) {
        bool all = true;
        for (int32_t v : f) {
          const GridPoint& p = m.grid[v];
          all &= (a == 0 ? p.x : a == 1 ? p.y : p.z) == side;
        }
        if (all) return true;
      }
    }
    return false;
  };
  for (const auto& [key, cycles] : faces) {
    if (cycles.size() > 2) return absl::StrFormat("a face is shared by %d cells", cycles.size());
    if (cycles.size() == 2) {
      if (cycles[0] != Reversed(cycles[1])) return "two cells share a face with the same orientation";
      continue;
    }
    if (on_box(key)) continue;
    const auto it = listed_labels.find(key);
    if (it == listed_labels.end()) {
      return absl::StrFormat("a %d-gon face belongs to one cell only, away from the box and from "
                             "excluded regions: the mesh is not conforming",
                             key.size());
    }
    const LabelPair l = it->second;
    if (!excluded.Contains(l[0]) && !(l[1] != kOutsideLabel && excluded.Contains(l[1]))) {
      return "a face of one cell only lies between two meshed regions";
    }
  }
  return "";
}

std::string CheckAgreesWithSurface(const VolumeMesh& m, const InterfaceMesh& s,
                                   const LabelSet& excluded, double tolerance) {
  // Surface triangles by their positions, with labels and orientation.
  using Key = std::array<Vec3, 3>;
  auto key_of = [](Vec3 a, Vec3 b, Vec3 c) {
    Key k = {a, b, c};
    std::sort(k.begin(), k.end());
    return k;
  };
  // Orientation-aware value: the cycle starting at the smallest point.
  auto cycle_of = [](std::vector<Vec3> c) {
    std::rotate(c.begin(), std::min_element(c.begin(), c.end()), c.end());
    return c;
  };
  std::map<Key, std::pair<std::vector<Vec3>, LabelPair>> surface;
  for (size_t t = 0; t < s.num_triangles(); ++t) {
    const LabelPair& l = s.labels[t];
    const bool out0 = excluded.Contains(l[0]);
    const bool out1 = l[1] == kOutsideLabel || excluded.Contains(l[1]);
    if (out0 && out1) continue;
    const auto& tri = s.triangles[t];
    const Vec3 &a = s.positions[tri[0]], &b = s.positions[tri[1]], &c = s.positions[tri[2]];
    surface[key_of(a, b, c)] = {cycle_of({a, b, c}), l};
  }
  size_t matched = 0;
  for (size_t t = 0; t < m.face_triangles.size(); ++t) {
    const auto& f = m.face_triangles[t];
    const Vec3 &a = m.positions[f[0]], &b = m.positions[f[1]], &c = m.positions[f[2]];
    const auto it = surface.find(key_of(a, b, c));
    if (it == surface.end()) return "a face triangle of the volume mesh is not a surface triangle";
    if (it->second.second != m.face_triangle_labels[t]) return "a face triangle has other labels";
    if (it->second.first != cycle_of({a, b, c})) return "a face triangle is oriented otherwise";
    ++matched;
  }
  for (size_t q = 0; q < m.face_quads.size(); ++q) {
    const auto& f = m.face_quads[q];
    const Vec3 p[4] = {m.positions[f[0]], m.positions[f[1]], m.positions[f[2]], m.positions[f[3]]};
    // The two surface triangles on either diagonal.
    int found = 0;
    for (int d = 0; d < 2; ++d) {
      const auto t1 = surface.find(key_of(p[d], p[d + 1], p[(d + 2) % 4]));
      const auto t2 = surface.find(key_of(p[d], p[(d + 2) % 4], p[(d + 3) % 4]));
      if (t1 != surface.end() && t2 != surface.end()) {
        if (t1->second.second != m.face_quad_labels[q] || t2->second.second != m.face_quad_labels[q]) {
          return "a face quad has other labels than its surface triangles";
        }
        if (t1->second.first != cycle_of({p[d], p[d + 1], p[(d + 2) % 4]})) {
          return "a face quad is oriented otherwise than its surface triangles";
        }
        ++found;
      }
    }
    if (found != 1) return "a face quad of the volume mesh is not two surface triangles";
    matched += 2;
  }
  if (matched != surface.size()) {
    return absl::StrFormat("%d surface triangles (of %d) are not faces of the volume mesh",
                           surface.size() - matched, surface.size());
  }
  // Region volumes: cells against the surface's enclosed volume.
  std::map<int32_t, double> cell_volume;
  ForEachCell(m, [&](const int32_t* v, int n, int32_t region) {
    Vec3 p[6];
    for (int k = 0; k < n; ++k) p[k] = m.positions[v[k]];
    cell_volume[region] += CellVolume6(static_cast<CellKind>(n), std::span<const Vec3>(p, n)) / 6;
  });
  const SurfaceStatistics stats = ComputeSurfaceStatistics(s);
  for (const RegionStatistics& r : stats.regions) {
    if (excluded.Contains(r.label)) {
      if (cell_volume.count(r.label)) return absl::StrFormat("excluded region %d has cells", r.label);
      continue;
    }
    const double v = cell_volume[r.label];
    if (std::abs(v - r.volume_mm3) > tolerance * std::abs(r.volume_mm3)) {
      return absl::StrFormat("region %d: cells %.12g mm^3, surface encloses %.12g", r.label, v,
                             r.volume_mm3);
    }
  }
  return "";
}

}  // namespace mmt::testing
