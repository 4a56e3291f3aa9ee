// Resolution reduction by the most frequent label of each K x K x K block.
#ifndef MMT_CORE_GRID_MODE_DOWNSAMPLE_H_
#define MMT_CORE_GRID_MODE_DOWNSAMPLE_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"

namespace mmt {

// Output voxel (i, j, k) is the mode of input voxels [Ki, Ki+K) x [Kj, Kj+K) x [Kk, Kk+K); ties
// go to the smallest label. Trailing voxels that do not fill a block are dropped (dims / K,
// rounded down). The output grid node sits at the block's centre and its spacing is K times
// the input's.
absl::StatusOr<VolumeGeometry> DownsampledGeometry(const VolumeGeometry& g, int factor);

class ModeDownsampler {
 public:
  ModeDownsampler(const VolumeGeometry& input, LabelType type, int factor);

  // Takes input slice `k` (in order). Every `factor` slices, returns the next output slice;
  // otherwise (and for the dropped trailing slices) returns null.
  std::shared_ptr<const std::vector<uint8_t>> AddSlice(const uint8_t* slice);

 private:
  template <typename T>
  void Reduce(uint8_t* out) const;

  std::array<int64_t, 3> in_dims_;
  LabelType type_;
  int factor_;
  int64_t out_nx_, out_ny_, out_nz_;
  int64_t slices_in_ = 0;
  std::vector<uint8_t> block_;  // `factor` input slices
};

}  // namespace mmt

#endif  // MMT_CORE_GRID_MODE_DOWNSAMPLE_H_
