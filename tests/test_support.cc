#include "tests/test_support.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include <unistd.h>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_format.h"

namespace mmt::testing {

int64_t UnmatchedDirectedEdges(const std::vector<Triangle>& triangles) {
  absl::flat_hash_map<std::pair<int32_t, int32_t>, int64_t> balance;
  for (const Triangle& t : triangles) {
    for (int e = 0; e < 3; ++e) {
      const int32_t a = t[e], b = t[(e + 1) % 3];
      if (a < b) {
        ++balance[{a, b}];
      } else {
        --balance[{b, a}];
      }
    }
  }
  int64_t unmatched = 0;
  for (const auto& [edge, n] : balance) unmatched += std::abs(n);
  return unmatched;
}

LabelVolume RandomVolume(const std::array<int64_t, 3>& dims, const std::vector<int32_t>& labels,
                         LabelType type, uint64_t seed) {
  VolumeGeometry g;
  g.dims = dims;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, labels.size() - 1);
  return MakeVolume(g, type, [&](int64_t, int64_t, int64_t) { return labels[pick(rng)]; });
}

std::string CheckRegionsClosed(const InterfaceMesh& mesh) {
  for (const RegionSurface& r : ExtractRegionSurfaces(mesh)) {
    const int64_t unmatched = UnmatchedDirectedEdges(r.triangles);
    if (unmatched != 0) {
      return absl::StrFormat("region %d: %d directed edges without a reverse", r.label, unmatched);
    }
  }
  return "";
}

std::string CheckNoDuplicateFaces(const InterfaceMesh& mesh) {
  absl::flat_hash_set<std::array<int32_t, 3>> seen;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::array<int32_t, 3> key = mesh.triangles[t];
    std::sort(key.begin(), key.end());
    if (!seen.insert(key).second) {
      return absl::StrFormat("triangle %d (%d %d %d) stored twice", t, key[0], key[1], key[2]);
    }
  }
  return "";
}

std::string CheckNoDuplicatePositions(const InterfaceMesh& mesh) {
  absl::flat_hash_map<std::array<double, 3>, size_t> seen;
  for (size_t v = 0; v < mesh.positions.size(); ++v) {
    auto [it, fresh] = seen.emplace(mesh.positions[v], v);
    if (!fresh) {
      return absl::StrFormat("vertices %d and %d at the same position (%g, %g, %g): a crack",
                             it->second, v, mesh.positions[v][0], mesh.positions[v][1],
                             mesh.positions[v][2]);
    }
  }
  absl::flat_hash_set<std::tuple<int32_t, int32_t, int32_t>> grid;
  for (const GridPoint& g : mesh.grid) {
    if (!grid.insert({g.x, g.y, g.z}).second) {
      return absl::StrFormat("two vertices share grid point (%d, %d, %d)", g.x, g.y, g.z);
    }
  }
  return "";
}

std::string CheckNoDegenerateTriangles(const InterfaceMesh& mesh) {
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      return absl::StrFormat("triangle %d repeats a vertex", t);
    }
    const Vec3 &a = mesh.positions[tri[0]], &b = mesh.positions[tri[1]], &c = mesh.positions[tri[2]];
    const Vec3 u = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const Vec3 n = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double area2 = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    const double scale = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    if (!(area2 > 1e-9 * scale)) return absl::StrFormat("triangle %d has zero area", t);
  }
  return "";
}

std::string CheckLabelOrder(const InterfaceMesh& mesh) {
  for (size_t t = 0; t < mesh.labels.size(); ++t) {
    const LabelPair& l = mesh.labels[t];
    if (l[0] == kOutsideLabel || l[0] == l[1] || (l[1] != kOutsideLabel && l[0] > l[1])) {
      return absl::StrFormat("triangle %d has label pair (%d, %d)", t, l[0], l[1]);
    }
  }
  return "";
}

std::string CheckAdjacentPairsHaveInterfaces(const LabelVolume& volume, const InterfaceMesh& mesh) {
  std::set<std::pair<int32_t, int32_t>> adjacent;
  const auto& d = volume.geometry().dims;
  for (int64_t k = 0; k < d[2]; ++k) {
    for (int64_t j = 0; j < d[1]; ++j) {
      for (int64_t i = 0; i < d[0]; ++i) {
        const int32_t a = volume.Get(i, j, k);
        const int64_t n[3][3] = {{i + 1, j, k}, {i, j + 1, k}, {i, j, k + 1}};
        for (const auto& q : n) {
          if (q[0] >= d[0] || q[1] >= d[1] || q[2] >= d[2]) continue;
          const int32_t b = volume.Get(q[0], q[1], q[2]);
          if (a != b) adjacent.insert({std::min(a, b), std::max(a, b)});
        }
      }
    }
  }
  std::set<std::pair<int32_t, int32_t>> present;
  for (const LabelPair& l : mesh.labels) present.insert({l[0], l[1]});
  for (const auto& p : adjacent) {
    if (!present.count(p)) {
      return absl::StrFormat("labels %d and %d touch but share no interface", p.first, p.second);
    }
  }
  return "";
}

std::string CheckInterfaceMesh(const LabelVolume& volume, const InterfaceMesh& mesh) {
  for (auto check : {&CheckRegionsClosed, &CheckNoDuplicateFaces, &CheckNoDuplicatePositions,
                     &CheckNoDegenerateTriangles, &CheckLabelOrder}) {
    std::string s = check(mesh);
    if (!s.empty()) return s;
  }
  return CheckAdjacentPairsHaveInterfaces(volume, mesh);
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string MakeTempDir(const std::string& name) {
  const char* base = std::getenv("TEST_TMPDIR");
  std::filesystem::path p = base != nullptr ? base : std::filesystem::temp_directory_path();
  p /= "mmt_test_" + name + "_" + std::to_string(::getpid());
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

}  // namespace mmt::testing
