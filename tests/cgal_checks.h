// Independent checks of interface meshes by CGAL (exact predicates), for the tests.
#ifndef MMT_TESTS_CGAL_CHECKS_H_
#define MMT_TESTS_CGAL_CHECKS_H_

#include <string>

#include "core/interface_mesh.h"

namespace mmt::testing {

// "" when no region's closed surface intersects itself (CGAL), else the first that does.
std::string CheckNoSelfIntersection(const InterfaceMesh& mesh);

// "" when no two triangles of the whole interface mesh without a common vertex meet (CGAL's
// exact predicates), whichever regions they bound: the per-region check above misses two
// interfaces of four different regions crossing.
std::string CheckNoCrossings(const InterfaceMesh& mesh);

}  // namespace mmt::testing

#endif  // MMT_TESTS_CGAL_CHECKS_H_
