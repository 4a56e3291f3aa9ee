// BoxPairGrid against brute force: every pair of overlapping boxes reported (from the lower
// id in a full sweep, from a moved box in a partial one), and nothing that does not overlap.
#include "core/refine/box_pair_grid.h"

#include <functional>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "gtest/gtest.h"

namespace mmt {
namespace {

Box3 RandomBox(std::mt19937& rng, double extent) {
  std::uniform_real_distribution<double> at(0, 5), size(0, extent);
  Box3 b;
  for (int k = 0; k < 3; ++k) {
    b.lo[k] = at(rng);
    b.hi[k] = b.lo[k] + size(rng);
  }
  return b;
}

std::set<std::pair<int32_t, int32_t>> Sweep(const BoxPairGrid& grid, int32_t n) {
  std::set<std::pair<int32_t, int32_t>> found;
  for (int32_t a = 0; a < n; ++a) {
    grid.ForEachOverlap(a, true, [&](int32_t b) {
      EXPECT_GT(b, a);
      EXPECT_TRUE(grid.box(a).Overlaps(grid.box(b))) << a << " " << b;
      found.insert({a, b});
    });
  }
  return found;
}

// The same pairs from ForEachPairInCells over all cells, in blocks of `block` cells.
std::set<std::pair<int32_t, int32_t>> CellSweep(const BoxPairGrid& grid, int64_t block) {
  std::set<std::pair<int32_t, int32_t>> found;
  BoxPairGrid::CellScratch<int32_t> scratch;
  for (int64_t c = 0; c < grid.num_cells(); c += block) {
    grid.ForEachPairInCells(c, std::min(grid.num_cells(), c + block), &scratch,
                            [](int32_t a) { return 3 * a + 1; },
                            [](int32_t a, int32_t* key, int32_t* drop) {
                              for (int k = 0; k < 3; ++k) {
                                key[k] = a;
                                drop[k] = -1;
                              }
                            },
                            [&](int32_t a, int32_t b, int32_t ta, int32_t tb) {
                              EXPECT_LT(a, b);
                              EXPECT_EQ(ta, 3 * a + 1);
                              EXPECT_EQ(tb, 3 * b + 1);
                              EXPECT_TRUE(grid.box(a).Overlaps(grid.box(b))) << a << " " << b;
                              found.insert({a, b});
                            });
  }
  return found;
}

// Every pair a < b of overlapping boxes, by brute force.
std::set<std::pair<int32_t, int32_t>> OverlappingPairs(const BoxPairGrid& grid, int32_t n) {
  std::set<std::pair<int32_t, int32_t>> pairs;
  for (int32_t a = 0; a < n; ++a) {
    for (int32_t b = a + 1; b < n; ++b) {
      if (grid.box(a).Overlaps(grid.box(b))) pairs.insert({a, b});
    }
  }
  return pairs;
}

// Drop keys: the pairs whose keys meet in a drop key are left out, the others all found. Keys
// from the id, a key a drop key whatever the id (as ForEachPairInCells requires).
TEST(BoxPairGrid, CellSweepLeavesOutPairsWithACommonDropKey) {
  std::mt19937 rng(5);
  const int32_t n = 600;
  std::vector<Box3> boxes(n);
  for (Box3& b : boxes) b = RandomBox(rng, 0.8);
  BoxPairGrid grid;
  grid.BuildByExtent(
      n, [&](size_t i) { return boxes[i]; }, 2.5, 2 * n + 1);
  auto key = [](int32_t a, int k) { return (a / 3 + 11 * k) % 40; };
  auto is_drop = [](int32_t key) { return key % 4 == 0; };
  std::set<std::pair<int32_t, int32_t>> expected;
  for (const auto& p : OverlappingPairs(grid, n)) {
    bool common = false;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        common |= key(p.first, i) == key(p.second, j) && is_drop(key(p.first, i));
      }
    }
    if (!common) expected.insert(p);
  }
  ASSERT_GT(expected.size(), 100u);
  ASSERT_LT(expected.size(), OverlappingPairs(grid, n).size());
  std::set<std::pair<int32_t, int32_t>> found;
  BoxPairGrid::CellScratch<char> scratch;
  grid.ForEachPairInCells(
      0, grid.num_cells(), &scratch, [](int32_t) { return char{0}; },
      [&](int32_t a, int32_t* keys, int32_t* drop) {
        for (int k = 0; k < 3; ++k) {
          keys[k] = key(a, k);
          drop[k] = is_drop(keys[k]) ? keys[k] : -1;
        }
      },
      [&](int32_t a, int32_t b, char, char) { found.insert({a, b}); });
  EXPECT_EQ(found, expected);
}

TEST(BoxPairGrid, FindsEveryOverlappingPairAfterMoves) {
  std::mt19937 rng(7);
  const int32_t n = 800;
  std::vector<Box3> boxes(n);
  for (Box3& b : boxes) b = RandomBox(rng, 0.6);
  BoxPairGrid grid;
  grid.Build(boxes, 0.4, 2 * n + 1);
  for (int round = 0; round < 4; ++round) {
    const std::set<std::pair<int32_t, int32_t>> expected = OverlappingPairs(grid, n);
    ASSERT_GT(expected.size(), 100u);
    EXPECT_EQ(Sweep(grid, n), expected) << "round " << round;
    EXPECT_EQ(CellSweep(grid, 7), expected) << "round " << round;
    // Moved boxes, some far: each finds every box it overlaps, and the sweep stays whole.
    std::uniform_int_distribution<int32_t> pick(0, n - 1);
    for (int k = 0; k < 50; ++k) {
      const int32_t id = pick(rng);
      boxes[id] = RandomBox(rng, k % 5 == 0 ? 3.0 : 0.6);
      grid.Update(id, boxes[id]);
      std::set<int32_t> near, want;
      grid.ForEachOverlap(id, false, [&](int32_t o) { near.insert(o); });
      for (int32_t o = 0; o < n; ++o) {
        if (o != id && grid.box(o).Overlaps(grid.box(id))) want.insert(o);
      }
      EXPECT_EQ(near, want) << "moved " << id;
    }
  }
}

// The smoothing's use: built once (cell edge from the boxes' mean extent), then every box moved
// a little at each later check, a few far; the sweep still finds exactly the overlapping pairs.
TEST(BoxPairGrid, BuiltByExtentThenEveryBoxMovedFindsEveryPair) {
  std::mt19937 rng(11);
  const int32_t n = 800;
  std::vector<Box3> boxes(n);
  for (Box3& b : boxes) b = RandomBox(rng, 0.8);
  BoxPairGrid grid, all;
  grid.BuildByExtent(
      n, [&](size_t i) { return boxes[i]; }, 2.5, 2 * n + 1);
  // The other grid built and moved whole, its blocks run backwards (any order must do); the
  // blocks hold kBlock ids, so more ids than one block.
  const int32_t m = static_cast<int32_t>(BoxPairGrid::kBlock) + n;
  std::vector<Box3> many(m);
  for (int32_t i = 0; i < m; ++i) many[i] = i < n ? boxes[i] : RandomBox(rng, 0.1);
  auto backwards = [](int64_t blocks, const std::function<void(int64_t)>& body) {
    for (int64_t b = blocks - 1; b >= 0; --b) body(b);
  };
  all.BuildByExtent(
      m, [&](size_t i) { return many[i]; }, 2.5, 2 * m + 1, backwards);
  std::uniform_real_distribution<double> shift(-0.05, 0.05);
  for (int round = 0; round < 3; ++round) {
    const std::set<std::pair<int32_t, int32_t>> expected = OverlappingPairs(grid, n);
    ASSERT_GT(expected.size(), 100u);
    EXPECT_EQ(Sweep(grid, n), expected) << "round " << round;
    EXPECT_EQ(CellSweep(grid, 1000), expected) << "round " << round;
    std::set<std::pair<int32_t, int32_t>> first;  // all's pairs among the first n ids
    for (const auto& p : CellSweep(all, 1000)) {
      if (p.second < n) first.insert(p);
    }
    EXPECT_EQ(first, expected) << "round " << round;
    for (int32_t id = 0; id < n; ++id) {
      if (id % 97 == 0) {
        boxes[id] = RandomBox(rng, 0.8);
      } else {
        for (int k = 0; k < 3; ++k) {
          const double d = shift(rng);
          boxes[id].lo[k] += d;
          boxes[id].hi[k] += d;
        }
      }
      grid.Update(id, boxes[id]);
      many[id] = boxes[id];
    }
    all.UpdateAll([&](int32_t id) { return many[id]; }, backwards);
  }
}

}  // namespace
}  // namespace mmt
