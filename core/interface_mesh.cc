#include "core/interface_mesh.h"

#include <algorithm>

#include "absl/container/flat_hash_map.h"
#include "core/grid/label_volume.h"

namespace mmt {

std::vector<int32_t> RegionLabels(const InterfaceMesh& mesh) {
  absl::flat_hash_map<int32_t, bool> seen;
  for (const LabelPair& p : mesh.labels) {
    for (int32_t l : p) {
      if (l != kOutsideLabel) seen.emplace(l, true);
    }
  }
  std::vector<int32_t> out;
  out.reserve(seen.size());
  for (const auto& [l, unused] : seen) out.push_back(l);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<RegionSurface> ExtractRegionSurfaces(const InterfaceMesh& mesh) {
  const std::vector<int32_t> labels = RegionLabels(mesh);
  absl::flat_hash_map<int32_t, int> index;
  for (size_t r = 0; r < labels.size(); ++r) index[labels[r]] = static_cast<int>(r);
  std::vector<RegionSurface> out(labels.size());
  for (size_t r = 0; r < labels.size(); ++r) out[r].label = labels[r];

  // Triangles per region, flipped to point out of the region.
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    const LabelPair& lp = mesh.labels[t];
    if (lp[0] != kOutsideLabel) out[index[lp[0]]].triangles.push_back(tri);
    if (lp[1] != kOutsideLabel) out[index[lp[1]]].triangles.push_back({tri[0], tri[2], tri[1]});
  }
  // Compact vertex numbering per region, in order of first use.
  std::vector<int32_t> local(mesh.num_vertices(), -1);
  for (RegionSurface& region : out) {
    for (Triangle& tri : region.triangles) {
      for (int32_t& v : tri) {
        if (local[v] < 0) {
          local[v] = static_cast<int32_t>(region.source_vertex.size());
          region.source_vertex.push_back(v);
          region.positions.push_back(mesh.positions[v]);
        }
        v = local[v];
      }
    }
    for (int32_t v : region.source_vertex) local[v] = -1;
  }
  return out;
}

VertexTriangles IncidentTriangles(const InterfaceMesh& mesh) {
  const size_t nv = mesh.num_vertices();
  VertexTriangles out;
  out.start.assign(nv + 1, 0);
  for (const Triangle& tri : mesh.triangles) {
    for (int32_t v : tri) ++out.start[v + 1];
  }
  for (size_t v = 0; v < nv; ++v) out.start[v + 1] += out.start[v];
  out.triangles.resize(out.start[nv]);
  std::vector<int32_t> fill(out.start.begin(), out.start.end() - 1);
  for (size_t t = 0; t < mesh.num_triangles(); ++t) {
    for (int32_t v : mesh.triangles[t]) out.triangles[fill[v]++] = static_cast<int32_t>(t);
  }
  return out;
}

}  // namespace mmt
