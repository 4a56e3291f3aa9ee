// The decomposition of single tetrahedra and cubes: every labelling yields closed, consistently
// oriented region surfaces and volume pieces that fill the cell exactly.
#include "core/sweep/cube_decomposition.h"

#include <map>
#include <random>
#include <set>

#include "core/sweep/cube_table.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"

namespace mmt::cube {
namespace {

using mmt::testing::UnmatchedDirectedEdges;

// 6 x signed volume enclosed by code triangles, about the origin (exact integers).
int64_t Volume6(const std::vector<Triangle>& tris) {
  int64_t v = 0;
  for (const Triangle& t : tris) {
    const Offset12 a = CodeOffset(t[0]), b = CodeOffset(t[1]), c = CodeOffset(t[2]);
    v += int64_t{a.x} * (int64_t{b.y} * c.z - int64_t{b.z} * c.y) -
         int64_t{a.y} * (int64_t{b.x} * c.z - int64_t{b.z} * c.x) +
         int64_t{a.z} * (int64_t{b.x} * c.y - int64_t{b.y} * c.x);
  }
  return v;
}

// 6 x volume of a cell as tetrahedra; fails the test if any part is not positive.
int64_t CellVolume6(const VolumeCell& c) {
  std::vector<std::array<int, 4>> parts;
  const auto& v = c.v;
  switch (c.type) {
    case CellType::kTet:
      parts = {{v[0], v[1], v[2], v[3]}};
      break;
    case CellType::kPyramid:
      parts = {{v[0], v[1], v[2], v[4]}, {v[0], v[2], v[3], v[4]}};
      break;
    case CellType::kPrism:
      parts = {{v[0], v[1], v[2], v[3]}, {v[1], v[2], v[3], v[4]}, {v[2], v[3], v[4], v[5]}};
      break;
  }
  int64_t total = 0;
  for (const auto& p : parts) {
    const int64_t o = Orient(p[0], p[1], p[2], p[3]);
    EXPECT_GT(o, 0) << "cell part not positively oriented";
    total += o;
  }
  return total;
}

// For each class: its closed surface (interfaces + the given boundary pieces) must be closed and
// enclose exactly the volume of its cells, mixed and pure.
void CheckPieces(const CubePieces& p, const std::vector<SurfaceTri>& boundary,
                 int64_t cell_volume6, const std::string& what) {
  std::map<int, std::vector<Triangle>> surface;
  for (const SurfaceTri& t : p.surface) {
    ASSERT_NE(t.inner, t.outer) << what;
    surface[t.inner].push_back({t.v[0], t.v[1], t.v[2]});
    surface[t.outer].push_back({t.v[0], t.v[2], t.v[1]});
  }
  for (const SurfaceTri& t : boundary) surface[t.inner].push_back({t.v[0], t.v[1], t.v[2]});
  for (const auto* list : {&p.surface, &boundary}) {
    for (const SurfaceTri& t : *list) {
      ASSERT_TRUE(t.v[0] != t.v[1] && t.v[1] != t.v[2] && t.v[0] != t.v[2]) << what;
      const Offset12 a = CodeOffset(t.v[0]), b = CodeOffset(t.v[1]), c = CodeOffset(t.v[2]);
      const int64_t n[3] = {int64_t{b.y - a.y} * (c.z - a.z) - int64_t{b.z - a.z} * (c.y - a.y),
                            int64_t{b.z - a.z} * (c.x - a.x) - int64_t{b.x - a.x} * (c.z - a.z),
                            int64_t{b.x - a.x} * (c.y - a.y) - int64_t{b.y - a.y} * (c.x - a.x)};
      ASSERT_TRUE(n[0] != 0 || n[1] != 0 || n[2] != 0) << what << ": zero-area triangle";
    }
  }
  std::map<int, int64_t> mixed, pure;
  for (const VolumeCell& c : p.mixed) mixed[c.cls] += CellVolume6(c);
  for (const VolumeCell& c : p.pure) {
    ASSERT_EQ(c.type, CellType::kTet) << what;
    pure[c.cls] += CellVolume6(c);
  }
  int64_t total = 0;
  for (const auto& [cls, tris] : surface) {
    EXPECT_EQ(UnmatchedDirectedEdges(tris), 0) << what << " class " << cls;
    EXPECT_EQ(Volume6(tris), mixed[cls]) << what << " class " << cls;
    EXPECT_EQ(Volume6(tris), pure[cls]) << what << " class " << cls;
    total += mixed[cls];
  }
  EXPECT_EQ(total, cell_volume6) << what;
}

TEST(CubeDecomposition, EveryLabellingOfEveryTetrahedron) {
  for (int parity = 0; parity < 2; ++parity) {
    const auto tets = CubeTets(parity);
    for (int t = 0; t < 5; ++t) {
      const auto& n = tets[t];
      const int64_t tet6 = std::abs(Orient(n[0], n[1], n[2], n[3]));
      ASSERT_GT(tet6, 0);
      for (int labelling = 0; labelling < 256; ++labelling) {
        std::array<uint8_t, 8> classes{};
        for (int c = 0; c < 4; ++c) classes[n[c]] = static_cast<uint8_t>((labelling >> (2 * c)) & 3);
        CubePieces pieces;
        SplitTet(n, classes, &pieces);
        // The tetrahedron's own faces close every class.
        std::vector<SurfaceTri> boundary;
        const int faces[4][4] = {{n[1], n[2], n[3], n[0]}, {n[0], n[2], n[3], n[1]},
                                 {n[0], n[1], n[3], n[2]}, {n[0], n[1], n[2], n[3]}};
        for (const auto& f : faces) {
          for (const ClassTri& ct : TriangulateFace(f[0], f[1], f[2], classes)) {
            SurfaceTri st{ct.v, ct.cls, kOutsideClass};
            if (Orient(st.v[0], st.v[1], st.v[2], f[3]) > 0) std::swap(st.v[1], st.v[2]);
            boundary.push_back(st);
          }
        }
        CheckPieces(pieces, boundary, tet6,
                    "parity " + std::to_string(parity) + " tet " + std::to_string(t) +
                        " labelling " + std::to_string(labelling));
        if (HasFailure()) return;
      }
    }
  }
}

std::vector<SurfaceTri> AllBoxPieces(const CubePieces& p) {
  std::vector<SurfaceTri> out;
  for (const auto& f : p.box) out.insert(out.end(), f.begin(), f.end());
  return out;
}

TEST(CubeDecomposition, RandomCubeLabellings) {
  std::mt19937 rng(7);
  for (int n = 0; n < 4000; ++n) {
    const int parity = n & 1;
    const int num_labels = 2 + n % 7;
    std::array<uint8_t, 8> classes;
    for (auto& c : classes) c = static_cast<uint8_t>(rng() % num_labels);
    const CubePieces pieces = SplitCube(parity, classes);
    CheckPieces(pieces, AllBoxPieces(pieces), 6 * 12 * 12 * 12, "cube " + std::to_string(n));
    if (HasFailure()) return;
  }
}

TEST(CubeTable, EntriesMatchTheDecompositionOfTheirPartition) {
  const CubeTable& table = CubeTable::Get();
  std::set<int> seen;
  for (int p = 0; p < kNumPartitions; ++p) {
    const auto& rgs = table.partition(p);
    int index = 0;
    for (int c = 1; c < 8; ++c) index += rgs[c] * kFactorial[c];
    ASSERT_EQ(table.partition_of_rgs_index(index), p);
    seen.insert(index);
    for (int parity = 0; parity < 2; ++parity) {
      const TableEntry& e = table.entry(parity, p);
      const CubePieces pieces = SplitCube(parity, rgs);
      ASSERT_EQ(e.surface.items.count, pieces.surface.size());
      ASSERT_EQ(e.mixed.items.count, pieces.mixed.size());
      ASSERT_EQ(e.pure.items.count, pieces.pure.size());
      for (int f = 0; f < 6; ++f) ASSERT_EQ(e.box[f].items.count, pieces.box[f].size());
      // Code lists hold exactly the codes the pieces use.
      std::set<uint8_t> used, listed;
      for (const SurfaceTri& t : e.tris(e.surface)) used.insert(t.v.begin(), t.v.end());
      for (uint8_t c : e.codes(e.surface)) listed.insert(c);
      ASSERT_EQ(used, listed);
    }
  }
  EXPECT_EQ(seen.size(), static_cast<size_t>(kNumPartitions));
}

// The shared quad of two neighbouring cubes' faces is split the same way from both sides: the
// pieces on the common face coincide as sets of positions.
TEST(CubeDecomposition, NeighbouringCubesAgreeOnTheirCommonFace) {
  std::mt19937 rng(11);
  for (int n = 0; n < 3000; ++n) {
    const int axis = n % 3, bit = 1 << axis;
    const int parity = (n / 3) & 1;
    std::array<uint8_t, 8> a, b;
    for (auto& c : a) c = static_cast<uint8_t>(rng() % 4);
    for (auto& c : b) c = static_cast<uint8_t>(rng() % 4);
    for (int c = 0; c < 8; ++c) {
      if (c & bit) b[c ^ bit] = a[c];  // b's low face = a's high face
    }
    const CubePieces pa = SplitCube(parity, a), pb = SplitCube(1 - parity, b);
    auto key = [&](const SurfaceTri& t, int shift) {
      std::set<std::array<int, 3>> k;
      for (uint8_t v : t.v) {
        Offset12 o = CodeOffset(v);
        int p[3] = {o.x, o.y, o.z};
        p[axis] += shift;
        k.insert({p[0], p[1], p[2]});
      }
      return std::make_pair(k, int{t.inner});
    };
    std::set<std::pair<std::set<std::array<int, 3>>, int>> fa, fb;
    for (const SurfaceTri& t : pa.box[2 * axis + 1]) fa.insert(key(t, 0));
    for (const SurfaceTri& t : pb.box[2 * axis]) fb.insert(key(t, 12));
    ASSERT_EQ(fa, fb) << "cube pair " << n;
  }
}

}  // namespace
}  // namespace mmt::cube
