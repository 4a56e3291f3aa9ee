#include "core/fe/shaping_grid.h"

namespace mmt {

std::vector<std::vector<int32_t>> TrianglesAroundVertices(const InterfaceMesh& mesh) {
  std::vector<std::vector<int32_t>> around(mesh.num_vertices());
  std::vector<int32_t> count(mesh.num_vertices(), 0);
  for (const Triangle& t : mesh.triangles) {
    for (int32_t v : t) ++count[v];
  }
  // Two spare: a flip gives a vertex one more triangle.
  for (size_t v = 0; v < around.size(); ++v) around[v].reserve(count[v] + 2);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int32_t v : mesh.triangles[t]) around[v].push_back(static_cast<int32_t>(t));
  }
  return around;
}

int EdgeTriangles(const InterfaceMesh& mesh, const std::vector<int32_t>& around_a, int32_t b,
                  int32_t* out, int capacity) {
  int n = 0;
  for (int32_t t : around_a) {
    const Triangle& tri = mesh.triangles[t];
    if (tri[0] == b || tri[1] == b || tri[2] == b) {
      if (n < capacity) out[n] = t;
      ++n;
    }
  }
  return n;
}

ShapingGrid::ShapingGrid(const InterfaceMesh& mesh, const InterfaceMesh* reference,
                         double max_distance_mm)
    : m_(mesh), version_(mesh.triangles.size(), 0) {
  const size_t n = m_.triangles.size();
  if (n == 0) return;
  std::vector<int32_t> ids(n);
  std::vector<Box3> boxes(n);
  double extent = 0.0;
  Box3 bounds{m_.positions[0], m_.positions[0]};
  for (size_t t = 0; t < n; ++t) {
    boxes[t] = TriangleBox(static_cast<int32_t>(t));
    ids[t] = static_cast<int32_t>(t);
    extent += std::max({boxes[t].hi[0] - boxes[t].lo[0], boxes[t].hi[1] - boxes[t].lo[1],
                        boxes[t].hi[2] - boxes[t].lo[2]});
    for (int k = 0; k < 3; ++k) {
      bounds.lo[k] = std::min(bounds.lo[k], boxes[t].lo[k]);
      bounds.hi[k] = std::max(bounds.hi[k], boxes[t].hi[k]);
    }
  }
  const double cell = extent <= 0 ? 1.0 : 1.5 * extent / static_cast<double>(n);
  double span = 0.0;
  for (int k = 0; k < 3; ++k) span = std::max(span, bounds.hi[k] - bounds.lo[k]);
  tolerance_ = 1e-10 * std::max(span, 1e-300);
  grid_.Build(bounds, cell, 2 * static_cast<int64_t>(n) + 1, ids, boxes);
  if (reference != nullptr && max_distance_mm >= 0 && std::isfinite(max_distance_mm) &&
      reference->num_vertices() > 0) {
    std::vector<int32_t> pid(reference->num_vertices());
    std::vector<Box3> pbox(reference->num_vertices());
    for (size_t v = 0; v < pid.size(); ++v) {
      pid[v] = static_cast<int32_t>(v);
      pbox[v] = {reference->positions[v], reference->positions[v]};
    }
    points_.Build(bounds, std::max(cell, max_distance_mm), 2 * static_cast<int64_t>(pid.size()) + 1,
                  pid, pbox);
    use_points_ = true;
  }
}

Box3 ShapingGrid::TriangleBox(int32_t t) const {
  const Triangle& tri = m_.triangles[t];
  return BoxOf({m_.positions[tri[0]], m_.positions[tri[1]], m_.positions[tri[2]]});
}

void ShapingGrid::Update(int32_t t) {
  ++version_[t];
  grid_.Add(t, TriangleBox(t), version_[t]);
}

}  // namespace mmt
