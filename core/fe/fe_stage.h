// The finite-element stage of a meshing run, the same for the command line and the service
// (so that their FE meshes agree byte for byte): one TetGen mesh per surface level.
#ifndef MMT_CORE_FE_FE_STAGE_H_
#define MMT_CORE_FE_FE_STAGE_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/fe/tetrahedral_mesher.h"
#include "core/interface_mesh.h"
#include "core/measure/mesh_summary.h"
#include "core/refine/surface_simplification.h"
#include "core/volume_mesh.h"

namespace mmt {

// One FE mesh and what it was made from.
struct FeLevelMesh {
  // The surface level it tetrahedralizes, numbered as the service's surface levels: 0 the
  // extracted (and smoothed) surface, i + 1 the i-th simplified level.
  int32_t level = 0;
  double fraction = 1.0;         // of that level (1: the unsimplified surface)
  int64_t target_triangles = 0;  // of that level; 0: by fraction
  VolumeMesh mesh;
  double seconds = 0;  // the tetrahedralization's wall time
};

// Tetrahedralizes each of `levels` (without levels, `surface`), in order; the first failure
// (InvalidArgument naming the region and the level) stops it. Cancellable between levels;
// reports progress as "tetrahedralize".
absl::StatusOr<std::vector<FeLevelMesh>> TetrahedralizeLevels(
    const InterfaceMesh& surface, const std::vector<SimplifyLevel>& levels,
    const FeMeshOptions& options, const ExecutionContext& context);

// Shapes each level for its FE mesh in place (core/fe/surface_shaping.h: edge flips between
// nearly coplanar triangles of one label pair; then core/fe/wedge_opening.h: vertex moves that
// open the narrow wedges of regions not in `exclude`), so that the levels written are the ones
// the FE meshes fill. `reference`: the extracted surface the levels were simplified from, whose
// vertices stay within `max_distance_mm` of each level as far as they were (mm; negative: the
// simplifier's default, half the smallest voxel spacing of `geometry`). Without levels nothing
// changes (the extracted surface is also the lattice volume mesh's). Returns the flips made,
// or the context's status when it is cancelled or past its deadline (checked before each
// level; the levels shaped so far stay shaped). `threads` evaluate the flips; the result does
// not depend on it.
absl::StatusOr<int64_t> ShapeLevelsForFe(const InterfaceMesh& reference,
                                         const VolumeGeometry& geometry, double max_distance_mm,
                                         const std::vector<int32_t>& exclude,
                                         const ExecutionContext& context,
                                         std::vector<SimplifyLevel>* levels, int threads = 1);

// The report's figures of an FE mesh (everything but `path`); `seconds` as given.
FeSummary SummarizeFeMesh(const FeLevelMesh& fe, int threads);

}  // namespace mmt

#endif  // MMT_CORE_FE_FE_STAGE_H_
