#include "tests/cgal_checks.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

#include <vector>

namespace mmt::testing {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using CgalMesh = CGAL::Surface_mesh<Kernel::Point_3>;

}  // namespace

std::string CheckNoSelfIntersection(const InterfaceMesh& mesh) {
  for (const RegionSurface& r : ExtractRegionSurfaces(mesh)) {
    CgalMesh m;
    std::vector<CgalMesh::Vertex_index> v;
    for (const Vec3& p : r.positions) v.push_back(m.add_vertex(Kernel::Point_3(p[0], p[1], p[2])));
    for (const Triangle& t : r.triangles) {
      if (m.add_face(v[t[0]], v[t[1]], v[t[2]]) == CgalMesh::null_face()) {
        return "region " + std::to_string(r.label) + " is not a manifold surface";
      }
    }
    if (CGAL::Polygon_mesh_processing::does_self_intersect(m)) {
      return "region " + std::to_string(r.label) + " intersects itself";
    }
  }
  return "";
}

std::string CheckNoCrossings(const InterfaceMesh& mesh) {
  using Box = CGAL::Box_intersection_d::Box_with_handle_d<double, 3, size_t,
                                                          CGAL::Box_intersection_d::ID_EXPLICIT>;
  std::vector<Kernel::Triangle_3> tris;
  std::vector<Box> boxes;
  for (size_t t = 0; t < mesh.num_triangles(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    auto point = [&](int k) {
      const Vec3& p = mesh.positions[tri[k]];
      return Kernel::Point_3(p[0], p[1], p[2]);
    };
    tris.emplace_back(point(0), point(1), point(2));
  }
  for (size_t t = 0; t < tris.size(); ++t) boxes.emplace_back(tris[t].bbox(), t);
  std::string found;
  CGAL::box_self_intersection_d(boxes.begin(), boxes.end(), [&](const Box& a, const Box& b) {
    const Triangle &ta = mesh.triangles[a.handle()], &tb = mesh.triangles[b.handle()];
    for (int32_t x : ta) {
      for (int32_t y : tb) {
        if (x == y) return;
      }
    }
    if (found.empty() && CGAL::do_intersect(tris[a.handle()], tris[b.handle()])) {
      found = "triangles " + std::to_string(a.handle()) + " and " + std::to_string(b.handle()) +
              " cross";
    }
  });
  return found;
}

}  // namespace mmt::testing
