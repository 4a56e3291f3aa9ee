// TrianglesIntersect against CGAL's exact predicates on lattice triangles, where touching,
// coplanar and crossing configurations are common and exact.
#include "core/refine/triangle_intersection.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/intersections.h>

#include <random>

#include "gtest/gtest.h"

namespace mmt {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

K::Point_3 P(const Vec3& p) { return {p[0], p[1], p[2]}; }

// Exact answer for triangles whose first `shared` vertices coincide: do they meet elsewhere?
bool Reference(const std::array<Vec3, 3>& a, const std::array<Vec3, 3>& b, int shared) {
  const K::Triangle_3 ta(P(a[0]), P(a[1]), P(a[2])), tb(P(b[0]), P(b[1]), P(b[2]));
  if (ta.is_degenerate() || tb.is_degenerate()) return true;
  if (shared == 0) return CGAL::do_intersect(ta, tb);
  if (shared == 1) {
    return CGAL::do_intersect(K::Segment_3(P(a[1]), P(a[2])), tb) ||
           CGAL::do_intersect(K::Segment_3(P(b[1]), P(b[2])), ta);
  }
  // Common edge a0-a1: they overlap iff coplanar with the apexes on the same side.
  if (CGAL::orientation(P(a[0]), P(a[1]), P(a[2]), P(b[2])) != CGAL::COPLANAR) return false;
  return CGAL::coplanar_orientation(P(a[0]), P(a[1]), P(a[2]), P(b[2])) == CGAL::POSITIVE;
}

TEST(TrianglesIntersect, AgreesWithExactPredicatesOnLatticeTriangles) {
  std::mt19937 rng(7);
  for (int lattice : {2, 3, 5}) {
    std::uniform_int_distribution<int> coordinate(0, lattice);
    auto point = [&]() {
      // Off the origin and scaled, as mesh coordinates are.
      return Vec3{10.0 + 0.25 * coordinate(rng), -3.0 + 0.25 * coordinate(rng),
                  0.25 * coordinate(rng)};
    };
    int counts[3][2] = {};
    for (int trial = 0; trial < 60000; ++trial) {
      const int shared = trial % 3;
      std::array<Vec3, 3> a = {point(), point(), point()}, b = {point(), point(), point()};
      for (int k = 0; k < shared; ++k) b[k] = a[k];
      // Flat lattices make coplanar pairs common; force some more.
      if (trial % 7 == 0) {
        for (auto* t : {&a, &b}) {
          for (Vec3& p : *t) p[2] = 0.0;
        }
      }
      bool distinct = true;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
          if ((i >= shared || j >= shared) && a[i] == b[j]) distinct = false;
        }
      }
      if (!distinct) continue;  // more vertices shared than declared
      const bool expected = Reference(a, b, shared);
      ++counts[shared][expected];
      ASSERT_EQ(TrianglesIntersect(a, b, shared, 1e-12), expected)
          << "shared " << shared << " trial " << trial;
    }
    for (int s = 0; s < 3; ++s) {
      EXPECT_GT(counts[s][0], 100) << s;
      EXPECT_GT(counts[s][1], 100) << s;
    }
  }
}

}  // namespace
}  // namespace mmt
