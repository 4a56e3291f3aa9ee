// A meshing run after extraction: smoothing, then simplification into levels of detail, the
// same for the command line and the service (so their outputs agree byte for byte).
#ifndef MMT_CORE_MESH_JOB_H_
#define MMT_CORE_MESH_JOB_H_

#include <cstdint>
#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/fe/tetrahedral_mesher.h"
#include "core/mesh_pipeline.h"
#include "core/refine/surface_simplification.h"
#include "core/refine/surface_smoothing.h"
#include "core/render/preview.h"

namespace mmt {

struct MeshJobOptions {
  MeshOptions mesh;               // mesh.threads also runs smoothing and simplification
  SmoothingOptions smoothing;     // iterations 0: none; its threads are mesh.threads'
  std::optional<SimplifyOptions> simplify;  // absent: no simplification
  int smooth_after = 0;           // iterations on each simplified level
  std::optional<PreviewOptions> preview;  // a picture of the meshes (core/render/preview.h)
  // Finite-element meshes of the surface levels (core/fe/fe_stage.h); needs mesh.surface.
  std::optional<FeMeshOptions> fe;
};

// OK, or InvalidArgument naming the first option out of range.
absl::Status ValidateMeshJobOptions(const MeshJobOptions& options);

// Whether the whole mesh must be in memory before any of it can go out.
inline bool NeedsWholeMesh(const MeshJobOptions& o) {
  return o.smoothing.iterations > 0 || o.simplify.has_value() || o.preview.has_value() ||
         o.fe.has_value();
}

struct RefinedMeshes {
  std::vector<SimplifyLevel> levels;  // one per fraction asked for; empty without simplify
  int64_t smoothing_limited_moves = 0;
  double smooth_s = 0, simplify_s = 0;  // seconds (smooth_s includes smooth_after)
  // With fe: the levels' shaping for their FE meshes (ShapeLevelsForFe), seconds and flips.
  double shape_s = 0;
  int64_t shape_flips = 0;
};

// Smooths result's surface (and volume, when it has cells) in place, then simplifies the
// surface into levels and smooths each by smooth_after; with fe, shapes the levels for their FE
// meshes (core/fe/fe_stage.h: the levels returned are the shaped ones). Cancellable through `context`.
absl::StatusOr<RefinedMeshes> RefineMeshes(const MeshJobOptions& options,
                                           const ExecutionContext& context, MeshResult* result);

}  // namespace mmt

#endif  // MMT_CORE_MESH_JOB_H_
