#include "core/measure/triangle_shape.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/vec3.h"

namespace mmt {
namespace {

constexpr double kDegrees = 180.0 / 3.14159265358979323846;

// The three angles of abc, radians, from atan2 (accurate for needles too).
std::array<double, 3> Angles(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 p[3] = {a, b, c};
  std::array<double, 3> out{};
  for (int k = 0; k < 3; ++k) {
    const Vec3 u = Sub(p[(k + 1) % 3], p[k]), w = Sub(p[(k + 2) % 3], p[k]);
    out[k] = std::atan2(Norm(Cross(u, w)), Dot(u, w));
  }
  return out;
}

}  // namespace

double SmallestAngleDeg(const Vec3& a, const Vec3& b, const Vec3& c) {
  const std::array<double, 3> t = Angles(a, b, c);
  return std::min({t[0], t[1], t[2]}) * kDegrees;
}

TriangleShape ComputeTriangleShape(const InterfaceMesh& mesh) {
  TriangleShape s;
  const size_t n = mesh.num_triangles();
  if (n == 0) return s;
  std::vector<double> smallest(n);
  double largest = 0.0;
  for (size_t t = 0; t < n; ++t) {
    const Triangle& tri = mesh.triangles[t];
    const std::array<double, 3> a =
        Angles(mesh.positions[tri[0]], mesh.positions[tri[1]], mesh.positions[tri[2]]);
    smallest[t] = std::min({a[0], a[1], a[2]}) * kDegrees;
    largest = std::max({largest, a[0] * kDegrees, a[1] * kDegrees, a[2] * kDegrees});
  }
  // Nearest rank: the ceil(p n / 100)-th smallest.
  auto percentile = [&](double p) {
    const size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * static_cast<double>(n)));
    const size_t i = std::clamp<size_t>(rank, 1, n) - 1;
    std::nth_element(smallest.begin(), smallest.begin() + i, smallest.end());
    return smallest[i];
  };
  s.min_angle_deg = *std::min_element(smallest.begin(), smallest.end());
  s.min_angle_p1_deg = percentile(1);
  s.min_angle_p5_deg = percentile(5);
  s.min_angle_median_deg = percentile(50);
  s.max_angle_deg = largest;
  return s;
}

}  // namespace mmt
