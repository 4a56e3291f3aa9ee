// Checks shared by the test suites: mesh properties that must hold for every input.
#ifndef MMT_TESTS_TEST_SUPPORT_H_
#define MMT_TESTS_TEST_SUPPORT_H_

#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"

namespace mmt::testing {

// Whether this build runs under a sanitizer (MMT_SANITIZE). Its suite looks for memory errors,
// undefined behaviour and races on every code path; the largest inputs of a test, there for
// sizes the small ones cannot show (a voxel-thin rib kept through smoothing), run in the
// Release suite only.
#ifdef MMT_SANITIZED_BUILD
inline constexpr bool kSanitizedBuild = true;
#else
inline constexpr bool kSanitizedBuild = false;
#endif
// Whether that sanitizer is ThreadSanitizer: its suite races the service's threads, so a test
// that repeats one streaming path over many mesh layouts (each checked byte for byte in the
// Release and AddressSanitizer suites) keeps one case per path there.
#ifdef MMT_THREAD_SANITIZED_BUILD
inline constexpr bool kThreadSanitizedBuild = true;
#else
inline constexpr bool kThreadSanitizedBuild = false;
#endif

// Directed edges (a, b) of `triangles` not cancelled by a reverse (b, a), counting
// multiplicity: 0 exactly when the surface is closed and consistently oriented.
int64_t UnmatchedDirectedEdges(const std::vector<Triangle>& triangles);

// i.i.d. labels drawn from `labels` (uniformly), deterministic for a seed.
LabelVolume RandomVolume(const std::array<int64_t, 3>& dims, const std::vector<int32_t>& labels,
                         LabelType type, uint64_t seed);

// A volume of `type` with geometry `g` filled by `label_of(i, j, k)`.
template <typename F>
LabelVolume MakeVolume(const VolumeGeometry& g, LabelType type, F label_of) {
  LabelVolume v = LabelVolume::Create(g, type).value();
  for (int64_t k = 0; k < g.dims[2]; ++k) {
    for (int64_t j = 0; j < g.dims[1]; ++j) {
      for (int64_t i = 0; i < g.dims[0]; ++i) v.Set(i, j, k, label_of(i, j, k));
    }
  }
  return v;
}

// Properties every interface mesh must have; each returns an empty string when it holds,
// else a description of the first violation.
std::string CheckRegionsClosed(const InterfaceMesh& mesh);     // per region, closed & oriented
std::string CheckNoDuplicateFaces(const InterfaceMesh& mesh);  // no vertex triple twice
std::string CheckNoDuplicatePositions(const InterfaceMesh& mesh);  // no cracks
std::string CheckNoDegenerateTriangles(const InterfaceMesh& mesh);
std::string CheckLabelOrder(const InterfaceMesh& mesh);        // canonical label pairs
// Every pair of 6-adjacent distinct labels of `volume` has an interface in `mesh`.
std::string CheckAdjacentPairsHaveInterfaces(const LabelVolume& volume, const InterfaceMesh& mesh);
// All of the above.
std::string CheckInterfaceMesh(const LabelVolume& volume, const InterfaceMesh& mesh);

// Whether two arrays (std::vector, Buffer) hold the same elements, byte for byte.
template <typename Array>
bool SameBytes(const Array& a, const Array& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
}

// Bytes of a file.
std::string ReadFileBytes(const std::string& path);
// A fresh empty directory under the test's temporary directory.
std::string MakeTempDir(const std::string& name);

}  // namespace mmt::testing

#endif  // MMT_TESTS_TEST_SUPPORT_H_
