// A volume meshed in pieces (SlicePiece), on several machines say, joined into the meshes of
// the whole volume.
#ifndef MMT_CORE_SWEEP_PIECE_STITCHING_H_
#define MMT_CORE_SWEEP_PIECE_STITCHING_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/interface_mesh.h"
#include "core/sweep/slab_sweep.h"
#include "core/volume_mesh.h"

namespace mmt {

// At most `count` (>= 1) pieces covering slices [0, slices) (>= 2) in z order, each sharing its
// last slice with the next one's first, with cube layer counts differing by at most one: fewer
// pieces than asked when the volume has fewer layers.
std::vector<SlicePiece> SplitIntoPieces(int64_t slices, int count);

// The whole volume's meshes from its pieces' (consumed; in the order of `layout`, made by
// SplitIntoPieces or laid out alike), each with its grid points: byte for byte the meshes of
// the volume meshed at once. Each piece above the first starts with the vertices of the slice it
// shares with the piece below, which ends with them: they are matched by grid point, checked to
// have the same positions, and kept once. DataLoss when the pieces do not fit together (a grid
// point outside its piece, a shared slice whose vertices differ, no grid points).
absl::StatusOr<InterfaceMesh> StitchSurfacePieces(std::vector<InterfaceMesh> pieces,
                                                  const std::vector<SlicePiece>& layout);
absl::StatusOr<VolumeMesh> StitchVolumePieces(std::vector<VolumeMesh> pieces,
                                              const std::vector<SlicePiece>& layout);

}  // namespace mmt

#endif  // MMT_CORE_SWEEP_PIECE_STITCHING_H_
