// The meshes of a volume held in memory, assembled straight into their final arrays.
#ifndef MMT_CORE_SWEEP_MESH_EXTRACTION_H_
#define MMT_CORE_SWEEP_MESH_EXTRACTION_H_

#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"
#include "core/sweep/slab_extractor.h"
#include "core/volume_mesh.h"

namespace mmt {

struct ExtractedMeshes {
  InterfaceMesh surface;  // when options.surface
  VolumeMesh volume;      // when options.volume
};

// Two passes over the slabs, each in parallel: the first counts what every slab contributes,
// which fixes every slab's place in the output; the second writes each slab in place. Memory:
// the volume, the meshes, and what the counting pass records (a few bytes per visited cube or
// plane vertex). The meshes are identical to the streaming sweep's (SlabSweep + MeshBuilder),
// for any thread count.
absl::StatusOr<ExtractedMeshes> ExtractMeshes(const LabelVolume& volume,
                                              const ExtractOptions& options, int threads,
                                              const ExecutionContext& context);

}  // namespace mmt

#endif  // MMT_CORE_SWEEP_MESH_EXTRACTION_H_
