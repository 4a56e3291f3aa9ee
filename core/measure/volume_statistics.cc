#include "core/measure/volume_statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>

#include "core/thread_pool.h"
#include "core/vec3.h"

namespace mmt {
namespace {



// Faces as outward cycles, per cell kind (this library's convention), and the pairs of faces
// meeting at each edge.
struct Shape {
  std::vector<std::vector<int>> faces;
  std::vector<std::array<int, 2>> adjacent;
};

Shape MakeShape(std::vector<std::vector<int>> faces) {
  Shape s{std::move(faces), {}};
  for (size_t a = 0; a < s.faces.size(); ++a) {
    for (size_t b = a + 1; b < s.faces.size(); ++b) {
      int shared = 0;
      for (int u : s.faces[a]) shared += std::count(s.faces[b].begin(), s.faces[b].end(), u);
      if (shared == 2) s.adjacent.push_back({static_cast<int>(a), static_cast<int>(b)});
    }
  }
  return s;
}

const Shape& ShapeOf(CellKind kind) {
  static const Shape tet = MakeShape({{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}});
  static const Shape pyramid =
      MakeShape({{0, 3, 2, 1}, {0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}});
  static const Shape prism =
      MakeShape({{0, 2, 1}, {3, 4, 5}, {0, 1, 4, 3}, {1, 2, 5, 4}, {2, 0, 3, 5}});
  return kind == CellKind::kTet ? tet : kind == CellKind::kPyramid ? pyramid : prism;
}

// Outward (area-weighted) normal of a planar polygon.
Vec3 FaceNormal(const std::vector<int>& f, std::span<const Vec3> v) {
  Vec3 n = {0, 0, 0};
  for (size_t i = 1; i + 1 < f.size(); ++i) {
    const Vec3 c = Cross(Sub(v[f[i]], v[f[0]]), Sub(v[f[i + 1]], v[f[0]]));
    n = {n[0] + c[0], n[1] + c[1], n[2] + c[2]};
  }
  return n;
}

struct Partial {
  double min = std::numeric_limits<double>::infinity();
  double max = -std::numeric_limits<double>::infinity();
  CellKind worst_kind = CellKind::kTet;
  int64_t worst_index = -1;
  std::map<int32_t, VolumeRegionStatistics> regions;
};

}  // namespace

std::array<double, 2> DihedralRange(CellKind kind, std::span<const Vec3> v) {
  const Shape& s = ShapeOf(kind);
  Vec3 normals[5];
  for (size_t f = 0; f < s.faces.size(); ++f) normals[f] = FaceNormal(s.faces[f], v);
  double lo = 180.0, hi = 0.0;
  for (const auto& [a, b] : s.adjacent) {
    const double c = Dot(normals[a], normals[b]) /
                     std::sqrt(Dot(normals[a], normals[a]) * Dot(normals[b], normals[b]));
    // Interior dihedral angle = pi - angle between outward normals.
    const double angle = 180.0 - std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / std::numbers::pi;
    lo = std::min(lo, angle);
    hi = std::max(hi, angle);
  }
  return {lo, hi};
}

double CellVolume6(CellKind kind, std::span<const Vec3> v) {
  auto tet = [&](int a, int b, int c, int d) {
    return Dot(Cross(Sub(v[b], v[a]), Sub(v[c], v[a])), Sub(v[d], v[a]));
  };
  // Quad faces are bilinear (straight edges): their share of the volume is the mean of their
  // two triangulations', so that two cells sharing a warped quad add up exactly.
  switch (kind) {
    case CellKind::kTet:
      return tet(0, 1, 2, 3);
    case CellKind::kPyramid:
      return 0.5 * (tet(0, 1, 2, 4) + tet(0, 2, 3, 4) + tet(0, 1, 3, 4) + tet(1, 2, 3, 4));
    case CellKind::kPrism: {
      // Divergence theorem with outward faces, origin at vertex 0: sum of det over faces.
      auto det = [&](int a, int b, int c) {
        const Vec3 pa = Sub(v[a], v[0]), pb = Sub(v[b], v[0]), pc = Sub(v[c], v[0]);
        return Dot(pa, Cross(pb, pc));
      };
      auto quad = [&](int a, int b, int c, int d) {
        return 0.5 * (det(a, b, c) + det(a, c, d) + det(a, b, d) + det(b, c, d));
      };
      return det(3, 4, 5) + quad(0, 1, 4, 3) + quad(1, 2, 5, 4) + quad(2, 0, 3, 5);  // bottom: 0
    }
  }
  return 0.0;
}

VolumeStatistics ComputeVolumeStatistics(const VolumeMesh& mesh, int threads) {
  VolumeStatistics out;
  out.vertices = static_cast<int64_t>(mesh.num_vertices());
  out.tets = static_cast<int64_t>(mesh.tets.size());
  out.pyramids = static_cast<int64_t>(mesh.pyramids.size());
  out.prisms = static_cast<int64_t>(mesh.prisms.size());
  out.face_triangles = static_cast<int64_t>(mesh.face_triangles.size());
  out.face_quads = static_cast<int64_t>(mesh.face_quads.size());
  // Fixed blocks per kind, combined in block order: volumes sum in the same order for any
  // thread count; the worst cell is the first in mesh order.
  struct Block {
    CellKind kind;
    int64_t begin, end;
  };
  constexpr int64_t kBlock = 65536;
  std::vector<Block> blocks;
  for (CellKind kind : {CellKind::kTet, CellKind::kPyramid, CellKind::kPrism}) {
    const int64_t n = kind == CellKind::kTet ? out.tets : kind == CellKind::kPyramid ? out.pyramids : out.prisms;
    for (int64_t b = 0; b < n; b += kBlock) blocks.push_back({kind, b, std::min(n, b + kBlock)});
  }
  std::vector<Partial> partial(blocks.size());
  ParallelFor(threads, static_cast<int64_t>(blocks.size()), [&](int, int64_t bi) {
    const Block& b = blocks[bi];
    Partial& p = partial[bi];
    Vec3 v[6];
    for (int64_t c = b.begin; c < b.end; ++c) {
      const int32_t* ids;
      int32_t region;
      if (b.kind == CellKind::kTet) {
        ids = mesh.tets[c].data();
        region = mesh.tet_regions[c];
      } else if (b.kind == CellKind::kPyramid) {
        ids = mesh.pyramids[c].data();
        region = mesh.pyramid_regions[c];
      } else {
        ids = mesh.prisms[c].data();
        region = mesh.prism_regions[c];
      }
      const int n = static_cast<int>(b.kind);
      for (int k = 0; k < n; ++k) v[k] = mesh.positions[ids[k]];
      const auto range = DihedralRange(b.kind, std::span<const Vec3>(v, n));
      if (range[0] < p.min) {
        p.min = range[0];
        p.worst_kind = b.kind;
        p.worst_index = c;
      }
      p.max = std::max(p.max, range[1]);
      VolumeRegionStatistics& r = p.regions[region];
      r.label = region;
      ++r.cells;
      r.volume_mm3 += CellVolume6(b.kind, std::span<const Vec3>(v, n)) / 6.0;
    }
    return absl::OkStatus();
  }).IgnoreError();
  std::map<int32_t, VolumeRegionStatistics> regions;
  out.min_dihedral_deg = blocks.empty() ? 0.0 : 180.0;
  out.max_dihedral_deg = 0.0;
  for (const Partial& p : partial) {
    if (p.min < out.min_dihedral_deg) {
      out.min_dihedral_deg = p.min;
      out.worst_kind = p.worst_kind;
      out.worst_index = p.worst_index;
    }
    out.max_dihedral_deg = std::max(out.max_dihedral_deg, p.max);
    for (const auto& [label, r] : p.regions) {
      VolumeRegionStatistics& t = regions[label];
      t.label = label;
      t.cells += r.cells;
      t.volume_mm3 += r.volume_mm3;
    }
  }
  for (const auto& [label, r] : regions) out.regions.push_back(r);
  if (out.worst_index >= 0) {
    const int32_t* ids = out.worst_kind == CellKind::kTet     ? mesh.tets[out.worst_index].data()
                         : out.worst_kind == CellKind::kPyramid ? mesh.pyramids[out.worst_index].data()
                                                                : mesh.prisms[out.worst_index].data();
    out.worst_region = out.worst_kind == CellKind::kTet     ? mesh.tet_regions[out.worst_index]
                       : out.worst_kind == CellKind::kPyramid ? mesh.pyramid_regions[out.worst_index]
                                                              : mesh.prism_regions[out.worst_index];
    const int n = static_cast<int>(out.worst_kind);
    Vec3 c = {0, 0, 0};
    for (int k = 0; k < n; ++k) {
      for (int a = 0; a < 3; ++a) c[a] += mesh.positions[ids[k]][a] / n;
    }
    out.worst_centroid = c;
  }
  return out;
}

std::vector<double> TetMinDihedralQuantiles(const VolumeMesh& mesh, std::span<const double> q) {
  std::vector<double> angles(mesh.tets.size());
  for (size_t t = 0; t < mesh.tets.size(); ++t) {
    const Vec3 v[4] = {mesh.positions[mesh.tets[t][0]], mesh.positions[mesh.tets[t][1]],
                       mesh.positions[mesh.tets[t][2]], mesh.positions[mesh.tets[t][3]]};
    angles[t] = DihedralRange(CellKind::kTet, std::span<const Vec3>(v, 4))[0];
  }
  std::vector<double> out;
  for (double f : q) {
    if (angles.empty()) {
      out.push_back(0);
      continue;
    }
    const size_t i = std::min(angles.size() - 1, static_cast<size_t>(f * (angles.size() - 1)));
    // The i-th smallest, as after a sort (a selection is linear, the sort is not).
    std::nth_element(angles.begin(), angles.begin() + static_cast<std::ptrdiff_t>(i), angles.end());
    out.push_back(angles[i]);
  }
  return out;
}

}  // namespace mmt
