// The interface mesh of a volume held in memory, assembled straight into its final arrays.
#ifndef MMT_CORE_INTERFACE_EXTRACTION_H_
#define MMT_CORE_INTERFACE_EXTRACTION_H_

#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/interface_mesh.h"
#include "core/label_volume.h"

namespace mmt {

// Two passes over the slabs, each in parallel: the first counts what every slab contributes
// (SlabExtractor::CountSurface), which fixes every slab's place in the output; the second
// extracts each slab into per-thread scratch and writes it to its place. Memory: the volume,
// the mesh, and per-thread scratch. The mesh is identical to the one the streaming sweep
// (SlabSweep + InterfaceMeshBuilder) produces, for any thread count.
absl::StatusOr<InterfaceMesh> ExtractInterfaceMesh(const LabelVolume& volume, int threads,
                                                   const ExecutionContext& context);

}  // namespace mmt

#endif  // MMT_CORE_INTERFACE_EXTRACTION_H_
