#include "core/grid/volume_crop.h"

#include <cstring>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace mmt {

absl::StatusOr<CropBox> ParseCropBox(std::string_view text_in, const std::array<int64_t, 3>& dims) {
  const absl::string_view text(text_in.data(), text_in.size());
  const std::vector<absl::string_view> axes = absl::StrSplit(text, ',');
  if (axes.size() != 3) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "crop box '%s' must be three ranges x0:x1,y0:y1,z0:z1", std::string(text)));
  }
  CropBox box;
  for (int a = 0; a < 3; ++a) {
    const std::vector<absl::string_view> ends = absl::StrSplit(axes[a], ':');
    if (ends.size() != 2) {
      return absl::InvalidArgumentError(
          absl::StrFormat("crop range '%s' must be begin:end", std::string(axes[a])));
    }
    int64_t v[2] = {0, dims[a]};
    for (int e = 0; e < 2; ++e) {
      const absl::string_view s = absl::StripAsciiWhitespace(ends[e]);
      if (s.empty()) continue;
      if (!absl::SimpleAtoi(s, &v[e])) {
        return absl::InvalidArgumentError(
            absl::StrFormat("crop bound '%s' is not an integer", std::string(s)));
      }
    }
    box.begin[a] = v[0];
    box.end[a] = v[1];
  }
  return box;
}

absl::StatusOr<VolumeGeometry> CroppedGeometry(const VolumeGeometry& g, const CropBox& box) {
  static constexpr char kAxis[] = "xyz";
  VolumeGeometry out = g;
  for (int a = 0; a < 3; ++a) {
    if (box.begin[a] < 0 || box.end[a] > g.dims[a] || box.begin[a] >= box.end[a]) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "crop range %d:%d along %c is empty or outside the volume's 0:%d", box.begin[a],
          box.end[a], kAxis[a], g.dims[a]));
    }
    out.dims[a] = box.end[a] - box.begin[a];
  }
  out.origin = g.IndexToPhysical(static_cast<double>(box.begin[0]),
                                 static_cast<double>(box.begin[1]),
                                 static_cast<double>(box.begin[2]));
  return out;
}

void CropSlice(const uint8_t* slice, int64_t nx, const CropBox& box, size_t label_size,
               uint8_t* out) {
  const int64_t w = box.end[0] - box.begin[0];
  for (int64_t j = box.begin[1]; j < box.end[1]; ++j) {
    std::memcpy(out, slice + (j * nx + box.begin[0]) * label_size, w * label_size);
    out += w * label_size;
  }
}

}  // namespace mmt
