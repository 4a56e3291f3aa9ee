#include "core/render/render_mesh.h"

#include <algorithm>
#include <map>
#include <span>

#include "absl/container/flat_hash_map.h"
#include "core/grid/label_volume.h"
#include "core/measure/volume_statistics.h"
#include "core/vec3.h"

namespace mmt {
namespace {

// 6 x signed volume of the tetrahedron (0, a, b, c).
double Det(const Vec3& a, const Vec3& b, const Vec3& c) { return Dot(a, Cross(b, c)); }

// A cell face: up to four vertices (-1 padded), oriented outward from its cell.
struct Face {
  std::array<int32_t, 4> v;
  int32_t region;
};
using FaceKey = std::array<int32_t, 4>;

FaceKey KeyOf(const std::array<int32_t, 4>& v) {
  FaceKey k = v;
  const int n = k[3] < 0 ? 3 : 4;
  std::sort(k.begin(), k.begin() + n);
  return k;
}

// Faces of a cell by local vertex indices (orientation fixed geometrically afterwards).
constexpr int kTetFaces[4][4] = {{0, 2, 1, -1}, {0, 1, 3, -1}, {1, 2, 3, -1}, {0, 3, 2, -1}};
constexpr int kPyramidFaces[5][4] = {
    {0, 3, 2, 1}, {0, 1, 4, -1}, {1, 2, 4, -1}, {2, 3, 4, -1}, {3, 0, 4, -1}};
constexpr int kPrismFaces[5][4] = {
    {0, 2, 1, -1}, {3, 4, 5, -1}, {0, 1, 4, 3}, {1, 2, 5, 4}, {2, 0, 3, 5}};

// Appends the faces of one cell, each turned to face away from the cell's centroid.
template <size_t N, size_t F>
void AddCellFaces(const std::vector<Vec3>& pos, const std::array<int32_t, N>& cell,
                  const int (&table)[F][4], int32_t region, std::vector<Face>* out) {
  Vec3 c = {0, 0, 0};
  for (int32_t v : cell) c = Add(c, pos[v]);
  c = Scale(c, 1.0 / N);
  for (const auto& f : table) {
    Face face{{-1, -1, -1, -1}, region};
    const int n = f[3] < 0 ? 3 : 4;
    Vec3 fc = {0, 0, 0}, normal = {0, 0, 0};
    for (int k = 0; k < n; ++k) {
      face.v[k] = cell[f[k]];
      fc = Add(fc, pos[face.v[k]]);
    }
    fc = Scale(fc, 1.0 / n);
    for (int k = 0; k < n; ++k) {  // Newell's normal
      normal = Add(normal, Cross(pos[face.v[k]], pos[face.v[(k + 1) % n]]));
    }
    if (Dot(normal, Sub(fc, c)) < 0) std::reverse(face.v.begin(), face.v.begin() + n);
    out->push_back(face);
  }
}

void AddFace(const std::array<int32_t, 4>& v, const LabelPair& labels, RenderMesh* m) {
  m->triangles.push_back({v[0], v[1], v[2]});
  m->labels.push_back(labels);
  if (v[3] >= 0) {
    m->triangles.push_back({v[0], v[2], v[3]});
    m->labels.push_back(labels);
  }
}

}  // namespace

RenderMesh RenderMeshOfSurface(const InterfaceMesh& mesh) {
  RenderMesh m;
  m.positions.assign(mesh.positions.begin(), mesh.positions.end());
  m.triangles.assign(mesh.triangles.begin(), mesh.triangles.end());
  m.labels.assign(mesh.labels.begin(), mesh.labels.end());
  // Enclosed volume by the divergence theorem about the bounding-box centre: the triangle's
  // normal points out of labels[0] and into labels[1].
  Vec3 lo = {0, 0, 0}, hi = {0, 0, 0};
  if (!m.positions.empty()) lo = hi = m.positions[0];
  for (const Vec3& p : m.positions) {
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  }
  const Vec3 centre = Scale(Add(lo, hi), 0.5);
  std::map<int32_t, RegionFigures> regions;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Triangle& tri = m.triangles[t];
    const double v6 = Det(Sub(m.positions[tri[0]], centre), Sub(m.positions[tri[1]], centre),
                          Sub(m.positions[tri[2]], centre));
    for (int side = 0; side < 2; ++side) {
      const int32_t label = m.labels[t][side];
      if (label == kOutsideLabel) continue;
      RegionFigures& r = regions[label];
      r.label = label;
      r.count += 1;
      r.volume_mm3 += (side == 0 ? v6 : -v6) / 6.0;
    }
  }
  for (const auto& [label, r] : regions) m.regions.push_back(r);
  return m;
}

RenderMesh RenderMeshOfVolume(const VolumeMesh& mesh) {
  RenderMesh m;
  m.volume = true;
  m.positions.assign(mesh.positions.begin(), mesh.positions.end());
  if (!mesh.face_triangles.empty() || !mesh.face_quads.empty()) {
    for (size_t f = 0; f < mesh.face_triangles.size(); ++f) {
      const Triangle& t = mesh.face_triangles[f];
      AddFace({t[0], t[1], t[2], -1}, mesh.face_triangle_labels[f], &m);
    }
    for (size_t f = 0; f < mesh.face_quads.size(); ++f) {
      AddFace(mesh.face_quads[f], mesh.face_quad_labels[f], &m);
    }
  } else {
    // Faces used once, or by cells of two regions. Each appears with the region of the cell it
    // was first met in as labels[0] (its outward side), in cell order: deterministic.
    std::vector<Face> faces;
    faces.reserve(4 * mesh.tets.size() + 5 * (mesh.pyramids.size() + mesh.prisms.size()));
    for (size_t c = 0; c < mesh.tets.size(); ++c) {
      AddCellFaces(m.positions, mesh.tets[c], kTetFaces, mesh.tet_regions[c], &faces);
    }
    for (size_t c = 0; c < mesh.pyramids.size(); ++c) {
      AddCellFaces(m.positions, mesh.pyramids[c], kPyramidFaces, mesh.pyramid_regions[c], &faces);
    }
    for (size_t c = 0; c < mesh.prisms.size(); ++c) {
      AddCellFaces(m.positions, mesh.prisms[c], kPrismFaces, mesh.prism_regions[c], &faces);
    }
    // key -> (first face index, other region or kOutsideLabel, times seen)
    struct Seen {
      size_t first;
      int32_t other;
      int count;
    };
    absl::flat_hash_map<FaceKey, Seen> seen;
    seen.reserve(faces.size());
    for (size_t f = 0; f < faces.size(); ++f) {
      auto [it, fresh] = seen.try_emplace(KeyOf(faces[f].v), Seen{f, kOutsideLabel, 1});
      if (!fresh) {
        it->second.count += 1;
        it->second.other = faces[f].region;
      }
    }
    for (size_t f = 0; f < faces.size(); ++f) {
      const Seen& s = seen.at(KeyOf(faces[f].v));
      if (s.first != f) continue;
      if (s.count == 2 && s.other == faces[f].region) continue;
      AddFace(faces[f].v, {faces[f].region, s.count == 1 ? kOutsideLabel : s.other}, &m);
    }
  }
  const VolumeStatistics stats = ComputeVolumeStatistics(mesh);
  for (const VolumeRegionStatistics& r : stats.regions) {
    m.regions.push_back({r.label, r.cells, r.volume_mm3});
  }
  if (stats.worst_index >= 0) {
    m.worst = WorstElement{stats.worst_centroid, stats.min_dihedral_deg, stats.worst_region};
  }
  return m;
}

}  // namespace mmt
