// The incremental sweep: slices go in, in z order; finished pieces of mesh come out, in z order.
#ifndef MMT_CORE_SLAB_SWEEP_H_
#define MMT_CORE_SLAB_SWEEP_H_

#include <cstdint>
#include <memory>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/label_volume.h"
#include "core/mesh_sink.h"
#include "core/slab_extractor.h"

namespace mmt {

// One z-slice of labels: dims[0] * dims[1] labels of the sweep's type, x fastest.
struct SliceRef {
  const uint8_t* data = nullptr;
  // Keeps `data` alive while the sweep needs it (empty when the caller guarantees it until
  // Finish() returns).
  std::shared_ptr<const void> keep_alive;
};

struct SweepOptions {
  ExtractOptions extract;  // surface and/or volume
  int threads = 1;  // >= 1; slabs are extracted on this many threads
  // Bound on slabs queued or being extracted; AddSlice blocks beyond it. 0: 2 * threads.
  int max_slabs_in_flight = 0;
};

// Memory held: the slices of the slabs in flight and their pieces. For each slab the sink
// receives the surface chunk, then the volume chunk (those asked for). Output is identical for
// every thread count, and to MeshVolume's.
class SlabSweep {
 public:
  static absl::StatusOr<std::unique_ptr<SlabSweep>> Create(const VolumeGeometry& geometry,
                                                           LabelType type,
                                                           const SweepOptions& options,
                                                           MeshSink* sink,
                                                           const ExecutionContext* context);
  ~SlabSweep();

  // Slice k = number of slices added so far. Fails after dims[2] slices, after cancellation,
  // or once the sink has failed.
  absl::Status AddSlice(SliceRef slice);
  // Waits for the remaining slabs; fails unless exactly dims[2] slices were added.
  absl::Status Finish();
  class Impl;

 private:
  explicit SlabSweep(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mmt

#endif  // MMT_CORE_SLAB_SWEEP_H_
