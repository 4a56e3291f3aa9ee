// The shape of a surface's triangles: the distribution of each triangle's smallest angle.
#ifndef MMT_CORE_MEASURE_TRIANGLE_SHAPE_H_
#define MMT_CORE_MEASURE_TRIANGLE_SHAPE_H_

#include "core/interface_mesh.h"

namespace mmt {

// Degrees. Percentiles by nearest rank over the triangles (the p-th: the smallest angle that at
// least p % of the triangles do not exceed); 0 for an empty mesh.
struct TriangleShape {
  double min_angle_deg = 0.0;     // the smallest angle of any triangle
  double min_angle_p1_deg = 0.0;  // 1st percentile of the triangles' smallest angles
  double min_angle_p5_deg = 0.0;  // 5th percentile
  double min_angle_median_deg = 0.0;
  double max_angle_deg = 0.0;  // the largest angle of any triangle
};

TriangleShape ComputeTriangleShape(const InterfaceMesh& mesh);

// The smallest angle of triangle abc, degrees (0 when degenerate).
double SmallestAngleDeg(const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace mmt

#endif  // MMT_CORE_MEASURE_TRIANGLE_SHAPE_H_
