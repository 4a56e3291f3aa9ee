// Cropping a label volume to an index box, slice by slice.
#ifndef MMT_CORE_GRID_VOLUME_CROP_H_
#define MMT_CORE_GRID_VOLUME_CROP_H_

#include <array>
#include <cstdint>
#include <string_view>

#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"

namespace mmt {

// Voxel index box [begin, end) along x, y, z.
struct CropBox {
  std::array<int64_t, 3> begin = {0, 0, 0};
  std::array<int64_t, 3> end = {0, 0, 0};
  friend bool operator==(const CropBox&, const CropBox&) = default;
};

// Parses "x0:x1,y0:y1,z0:z1" (half-open voxel index ranges; an empty bound means the volume's
// start or end, e.g. "10:,:,5:60").
absl::StatusOr<CropBox> ParseCropBox(std::string_view text, const std::array<int64_t, 3>& dims);

// The geometry of `box` cut out of `g`; fails when the box is empty or leaves the volume.
absl::StatusOr<VolumeGeometry> CroppedGeometry(const VolumeGeometry& g, const CropBox& box);

// Copies the box's rows of input slice `slice` (full width `nx`) into `out`.
void CropSlice(const uint8_t* slice, int64_t nx, const CropBox& box, size_t label_size, uint8_t* out);

}  // namespace mmt

#endif  // MMT_CORE_GRID_VOLUME_CROP_H_
