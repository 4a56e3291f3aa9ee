// Distances between triangle surfaces, sampled.
#ifndef MMT_CORE_REFINE_MESH_DISTANCE_H_
#define MMT_CORE_REFINE_MESH_DISTANCE_H_

#include <span>

#include "core/interface_mesh.h"

namespace mmt {

// Squared distance from p to the closed triangle abc.
double PointTriangleDistance2(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

// The largest distance from points sampled on `from` (every vertex, and `per_triangle`
// stratified points inside each triangle) to the surface `to` (its closest point, exactly).
double SampledDistance(std::span<const Vec3> from_positions, std::span<const Triangle> from_triangles,
                       std::span<const Vec3> to_positions, std::span<const Triangle> to_triangles,
                       int per_triangle, int threads = 1);

// max(SampledDistance(a, b), SampledDistance(b, a)): the symmetric sampled Hausdorff distance.
double HausdorffDistance(const InterfaceMesh& a, const InterfaceMesh& b, int per_triangle,
                         int threads = 1);

}  // namespace mmt

#endif  // MMT_CORE_REFINE_MESH_DISTANCE_H_
