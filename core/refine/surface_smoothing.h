// Smoothing of the interface mesh that keeps every interface shared, every curve a curve and
// every box vertex on its box, optionally moving a volume mesh's vertices along.
#ifndef MMT_CORE_REFINE_SURFACE_SMOOTHING_H_
#define MMT_CORE_REFINE_SURFACE_SMOOTHING_H_

#include <cstdint>

#include "absl/status/status.h"
#include "core/execution_context.h"
#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt {

enum class SmoothingMethod { kTaubin, kLaplacian, kSinc };

// Largest pass band of the windowed-sinc filter (exclusive).
inline constexpr double kMaxPassBand = 2.0;

struct SmoothingOptions {
  int iterations = 0;
  // Sinc: the windowed-sinc low-pass filter (windowed_sinc.h) of degree `iterations` with pass
  // band `pass_band`, applied as one move per vertex; Taubin: each iteration a lambda step then
  // a mu step (no shrinkage); Laplacian: lambda steps (the paper's v += lambda * mean(v_i - v)).
  SmoothingMethod method = SmoothingMethod::kSinc;
  double lambda = 0.5;
  double mu = -0.53;
  double pass_band = 0;  // in (0, 2); 0: DefaultPassBand(iterations) (windowed_sinc.h)
  // Every vertex stays within this distance (mm) of where it started; 0: the default,
  // kDefaultMaxMoveVoxels times the smallest voxel spacing; infinite (or negative): no limit.
  double max_move_mm = 0;
  // Sinc: then give every region back the volume it enclosed (see SmoothMeshes).
  bool preserve_volume = true;
  int threads = 1;
};
inline constexpr double kDefaultMaxMoveVoxels = 1.0;
// Sinc with preserve_volume: the volume restoration is repeated after the checks while a
// region's volume is further than this (relative) from its start, at most kVolumeRounds times.
inline constexpr double kVolumeTolerance = 1e-3;
inline constexpr int kVolumeRounds = 3;

// The largest move `options` allow on `geometry`'s grid, mm (+inf: none).
double MaxMoveMm(const SmoothingOptions& options, const VolumeGeometry& geometry);

struct SmoothingReport {
  int64_t limited_moves = 0;  // vertex steps scaled back or refused to keep elements valid
};

// Taubin and Laplacian move, per step, each vertex by the step's factor times its Laplacian:
//   patch vertices towards the mean of their neighbours (within their patch),
//   junction-curve vertices towards the mean of their two curve neighbours,
//   corners not at all,
// then projects the move onto the box planes the vertex lies on (box face or edge; box corners
// stay). A step that would flip a triangle against its original orientation, or shrink it to a
// sliver of its area, is halved for the vertices involved, down to nothing. Sinc runs the same
// Laplacian (the same neighbours, the same box projection) through the filter's Chebyshev
// recursion, then makes the filtered position each vertex's one move, checked the same way.
// Every move is first shortened to keep the vertex within MaxMoveMm of its start.
//
// With `volume`, the volume mesh's vertices that are surface vertices (same grid point) move
// with the surface, its interior vertices are relaxed the same way (constrained to the box
// where they lie on it), and a step that would invert a cell or flatten it below 5 % of its
// original volume is scaled back in the same way, for both meshes at once: the two stay
// seamless and every cell stays positive. `geometry` is the grid the meshes were made on.
absl::Status SmoothMeshes(const VolumeGeometry& geometry, const SmoothingOptions& options,
                          const ExecutionContext& context, InterfaceMesh* surface,
                          VolumeMesh* volume, SmoothingReport* report);

}  // namespace mmt

#endif  // MMT_CORE_REFINE_SURFACE_SMOOTHING_H_
