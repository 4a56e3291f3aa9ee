// The incremental sweep: slices go in, in z order; finished pieces of mesh come out, in z order.
#ifndef MMT_CORE_SWEEP_SLAB_SWEEP_H_
#define MMT_CORE_SWEEP_SLAB_SWEEP_H_

#include <cstdint>
#include <memory>
#include <optional>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/grid/label_volume.h"
#include "core/sweep/mesh_sink.h"
#include "core/sweep/slab_extractor.h"

namespace mmt {

// One z-slice of labels: dims[0] * dims[1] labels of the sweep's type, x fastest.
struct SliceRef {
  const uint8_t* data = nullptr;
  // Keeps `data` alive while the sweep needs it (empty when the caller guarantees it until
  // Finish() returns).
  std::shared_ptr<const void> keep_alive;
};

// Slices [first_slice, end_slice) of a volume (at least 2): the cube layers between them, one
// piece of a volume meshed by several sweeps, on several machines say. A piece's meshes number
// their vertices as the whole volume's do, except that a piece above z = 0 lists the vertices
// of its first slice first, which the piece below lists last (see SlabVertices); StitchPieces
// (core/sweep/piece_stitching.h) joins the pieces into the whole volume's meshes, byte for byte.
struct SlicePiece {
  int64_t first_slice = 0;
  int64_t end_slice = 0;
  friend bool operator==(const SlicePiece&, const SlicePiece&) = default;
};

// OK when `piece` is one of a volume of `slices` slices; else InvalidArgument.
absl::Status ValidatePiece(const SlicePiece& piece, int64_t slices);

struct SweepOptions {
  ExtractOptions extract;  // surface and/or volume
  std::optional<SlicePiece> piece;  // absent: the whole volume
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

  // Slice k = number of slices added so far (plus the piece's first slice). Fails after the
  // last slice, after cancellation, or once the sink has failed.
  absl::Status AddSlice(SliceRef slice);
  // Waits for the remaining slabs; fails unless every slice was added.
  absl::Status Finish();
  class Impl;

 private:
  explicit SlabSweep(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mmt

#endif  // MMT_CORE_SWEEP_SLAB_SWEEP_H_
