// A volume meshed in z-pieces, each by its own pipeline (as the servers of a scale-out run
// mesh them), and the comparison with meshing it whole.
#ifndef MMT_TESTS_PIECE_SUPPORT_H_
#define MMT_TESTS_PIECE_SUPPORT_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"
#include "core/mesh_pipeline.h"

namespace mmt::testing {

// One piece of `volume` meshed by a pipeline fed its slices only (`options.piece` set to it).
absl::StatusOr<MeshResult> MeshPiece(const LabelVolume& volume, MeshOptions options,
                                     const SlicePiece& piece);

// `volume` split into `count` pieces (SplitIntoPieces), each meshed by MeshPiece, stitched.
absl::StatusOr<MeshResult> MeshInPieces(const LabelVolume& volume, const MeshOptions& options, int count);

// The first array in which `a` and `b` differ (grid points, positions, elements, labels,
// regions; surface and volume), or an empty string when they are byte for byte the same.
std::string FirstDifference(const MeshResult& a, const MeshResult& b);

}  // namespace mmt::testing

#endif  // MMT_TESTS_PIECE_SUPPORT_H_
