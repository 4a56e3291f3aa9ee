// Orthogonal slices of a label volume with a mesh's intersection lines.
#ifndef MMT_CORE_RENDER_SLICE_RENDERER_H_
#define MMT_CORE_RENDER_SLICE_RENDERER_H_

#include <array>
#include <cstdint>
#include <vector>

#include "core/grid/label_volume.h"
#include "core/render/render_mesh.h"

namespace mmt {

// A slice through the voxel centres of index plane `index` along `axis`. It shows index axes
// (u, v) = (1, 2) for axis 0, (0, 2) for axis 1, (0, 1) for axis 2: u to the right, v up.
// Slice coordinates (x, y), in voxels: voxel (u, v) covers x in [u, u + 1) and
// y in [rows - 1 - v, rows - v) (row 0 on top), so voxel centre u sits at x = u + 0.5.
struct Slice {
  int axis = 2;
  int64_t index = 0;
  int u_axis = 0, v_axis = 1;
  int columns = 0, rows = 0;
  std::vector<int32_t> labels;    // rows x columns, row 0 on top
  double u_mm = 1.0, v_mm = 1.0;  // voxel size along u and v (spacing)
  // The mesh's intersection with the plane, in slice coordinates: x0, y0, x1, y1 each.
  std::vector<std::array<double, 4>> segments;
};

// The plane index_axis = index + kSliceOffset (in voxels) cuts the mesh: the offset keeps it
// off the twelfth-voxel lattice where the unsmoothed mesh's vertices lie, so no face lies in
// it; the intersection lines are then within 1/64 voxel of the label boundary at the centres.
inline constexpr double kSliceOffset = 1.0 / 64.0;

// The mesh's vertices in the volume's continuous voxel index space.
std::vector<Vec3> IndexPositions(const RenderMesh& mesh, const VolumeGeometry& geometry);

// The slice, and the segments of the faces (in index space, see IndexPositions) crossing it.
Slice MakeSlice(const LabelVolume& volume, const RenderMesh& mesh,
                const std::vector<Vec3>& index_positions, int axis, int64_t index);

}  // namespace mmt

#endif  // MMT_CORE_RENDER_SLICE_RENDERER_H_
