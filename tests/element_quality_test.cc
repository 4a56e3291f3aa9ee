// The dihedral angles of every element shape the tables can produce, computed exhaustively over
// all 8280 (parity, corner partition) entries, for cubic and for 1:1:2 voxels: the bounds the
// README states ("no ill finite element", measured).
#include <span>

#include "core/execution_context.h"
#include "core/grid/phantom.h"
#include "core/measure/volume_statistics.h"
#include "core/mesh_pipeline.h"
#include "core/sweep/cube_table.h"
#include "gtest/gtest.h"

namespace mmt {
namespace {

struct Range {
  double min = 180.0, max = 0.0;
};

Range AllShapes(double z_spacing, bool pure) {
  const cube::CubeTable& table = cube::CubeTable::Get();
  Range r;
  for (int e = 0; e < 2 * cube::kNumPartitions; ++e) {
    const cube::TableEntry& entry = table.entry(e);
    for (const cube::VolumeCell& cell : entry.cells(pure ? entry.pure : entry.mixed)) {
      const int n = static_cast<int>(cell.type);
      Vec3 v[6];
      for (int k = 0; k < n; ++k) {
        const cube::Offset12 o = cube::CodeOffset(cell.v[k]);
        v[k] = {o.x / 12.0, o.y / 12.0, o.z * z_spacing / 12.0};
      }
      const auto kind = static_cast<CellKind>(n);
      EXPECT_GT(CellVolume6(kind, std::span<const Vec3>(v, n)), 0.0);
      const auto d = DihedralRange(kind, std::span<const Vec3>(v, n));
      r.min = std::min(r.min, d[0]);
      r.max = std::max(r.max, d[1]);
    }
  }
  return r;
}

TEST(ElementQuality, DihedralBoundsOverEveryTemplateShape) {
  // Measured: cubic voxels 19.47 / 146-150 degrees (mixed), 15.79 / 150 (pure tetrahedra);
  // 1:1:2 voxels 15.79 / 160.53 (mixed), 9.45 / 160.53 (pure).
  const Range cubic_mixed = AllShapes(1.0, false), cubic_pure = AllShapes(1.0, true);
  const Range tall_mixed = AllShapes(2.0, false), tall_pure = AllShapes(2.0, true);
  EXPECT_GE(cubic_mixed.min, 19.47);
  EXPECT_GE(cubic_pure.min, 15.79);
  EXPECT_LE(cubic_mixed.max, 150.0 + 1e-9);
  EXPECT_LE(cubic_pure.max, 150.0 + 1e-9);
  EXPECT_GE(tall_mixed.min, 15.79);
  EXPECT_GE(tall_pure.min, 9.44);
  EXPECT_LE(tall_mixed.max, 160.53);
  EXPECT_LE(tall_pure.max, 160.53);
  // And the bounds are attained (the computation is not vacuous).
  EXPECT_LT(cubic_pure.min, 15.80);
  EXPECT_LT(tall_pure.min, 9.46);
}

TEST(ElementQuality, MeshStatisticsStayWithinTheBounds) {
  const LabelVolume v = MousePhantom(48).value();  // 1:1:1.5 voxels, between the two cases
  MeshOptions o;
  o.volume = true;
  o.surface = false;
  ExecutionContext context;
  const MeshResult r = MeshVolume(v, o, context).value();
  const VolumeStatistics s = ComputeVolumeStatistics(r.volume, 2);
  EXPECT_GE(s.min_dihedral_deg, 9.44);
  EXPECT_LE(s.max_dihedral_deg, 160.53);
  EXPECT_GE(s.worst_index, 0);
  EXPECT_EQ(s.tets + s.pyramids + s.prisms, static_cast<int64_t>(r.volume.num_cells()));
  // The worst element's reported location lies inside the volume's box.
  for (int a = 0; a < 3; ++a) {
    const double lo = v.geometry().origin[a];
    const double hi = lo + (v.geometry().dims[a] - 1) * v.geometry().spacing[a];
    EXPECT_GE(s.worst_centroid[a], lo);
    EXPECT_LE(s.worst_centroid[a], hi);
  }
  // The statistics do not depend on the thread count.
  const VolumeStatistics one = ComputeVolumeStatistics(r.volume, 1);
  EXPECT_EQ(one.min_dihedral_deg, s.min_dihedral_deg);
  EXPECT_EQ(one.worst_index, s.worst_index);
  ASSERT_EQ(one.regions.size(), s.regions.size());
  for (size_t i = 0; i < s.regions.size(); ++i) EXPECT_EQ(one.regions[i].volume_mm3, s.regions[i].volume_mm3);
}

}  // namespace
}  // namespace mmt
