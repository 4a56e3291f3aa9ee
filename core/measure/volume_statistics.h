// Measures of a volume mesh: element counts, region volumes, dihedral angles.
#ifndef MMT_CORE_MEASURE_VOLUME_STATISTICS_H_
#define MMT_CORE_MEASURE_VOLUME_STATISTICS_H_

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt {

enum class CellKind : uint8_t { kTet = 4, kPyramid = 5, kPrism = 6 };

// Smallest and largest dihedral angle (degrees) between adjacent faces of a cell given by its
// vertex positions in this library's cell convention (see VolumeMesh).
std::array<double, 2> DihedralRange(CellKind kind, std::span<const Vec3> vertices);
// 6 x signed volume of the cell (positive when positively oriented), quad faces bilinear.
double CellVolume6(CellKind kind, std::span<const Vec3> vertices);

struct VolumeRegionStatistics {
  int32_t label = 0;
  int64_t cells = 0;
  double volume_mm3 = 0.0;
};

struct VolumeStatistics {
  int64_t vertices = 0;
  int64_t tets = 0, pyramids = 0, prisms = 0;
  int64_t face_triangles = 0, face_quads = 0;
  std::vector<VolumeRegionStatistics> regions;  // sorted by label
  double min_dihedral_deg = 0.0, max_dihedral_deg = 0.0;
  // The cell with the smallest dihedral angle (the first such, in mesh order).
  CellKind worst_kind = CellKind::kTet;
  int64_t worst_index = -1;  // within its kind's array
  int32_t worst_region = 0;
  Vec3 worst_centroid = {0, 0, 0};
};

// `threads` share the work; the result does not depend on their number.
VolumeStatistics ComputeVolumeStatistics(const VolumeMesh& mesh, int threads = 1);

// Quantiles (each in [0, 1]) of the tetrahedra's smallest dihedral angles, degrees: e.g. 0.01
// gives the angle that 1 % of the tetrahedra are below. 0 for a mesh without tetrahedra.
std::vector<double> TetMinDihedralQuantiles(const VolumeMesh& mesh, std::span<const double> q);

}  // namespace mmt

#endif  // MMT_CORE_MEASURE_VOLUME_STATISTICS_H_
