#include "core/io/spacing_guard.h"

#include <zlib.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"

namespace mmt {
namespace {

absl::Status BadSpacing(const std::string& path, int axis, double value) {
  return absl::InvalidArgumentError(absl::StrFormat(
      "'%s': voxel spacing along %c is %g in the file's header: it must be a finite positive "
      "number of mm",
      path, "xyz"[axis], value));
}

absl::Status CheckNifti(const std::string& path) {
  gzFile f = gzopen(path.c_str(), "rb");  // reads plain files too
  if (f == nullptr) return absl::OkStatus();
  unsigned char h[540];
  const int n = gzread(f, h, sizeof(h));
  gzclose(f);
  int32_t size;
  if (n < 348) return absl::OkStatus();
  std::memcpy(&size, h, 4);
  if (size == 348) {  // NIfTI-1: float pixdim[8] at byte 76
    for (int a = 0; a < 3; ++a) {
      float v;
      std::memcpy(&v, h + 76 + 4 * (a + 1), 4);
      if (!std::isfinite(v) || v == 0.0f) return BadSpacing(path, a, v);
    }
  } else if (size == 540 && n >= 540) {  // NIfTI-2: double pixdim[8] at byte 104
    for (int a = 0; a < 3; ++a) {
      double v;
      std::memcpy(&v, h + 104 + 8 * (a + 1), 8);
      if (!std::isfinite(v) || v == 0.0) return BadSpacing(path, a, v);
    }
  }
  // Byte-swapped or unknown headers are left to the reader. Negative pixdim passes through ITK
  // and is refused by ValidateGeometry.
  return absl::OkStatus();
}

// Text headers: NRRD "spacings: a b c" (ends at a blank line), MetaImage "ElementSpacing = a b
// c" (ends at ElementDataFile).
absl::Status CheckTextHeader(const std::string& path, absl::string_view key) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  for (int lines = 0; lines < 200 && std::getline(in, line) && !line.empty(); ++lines) {
    absl::string_view l = absl::StripAsciiWhitespace(line);
    if (absl::StartsWith(l, "ElementDataFile")) break;
    if (!absl::StartsWith(l, key)) continue;
    l.remove_prefix(key.size());
    l = absl::StripAsciiWhitespace(l);
    if (!l.empty() && (l[0] == ':' || l[0] == '=')) l.remove_prefix(1);
    int axis = 0;
    for (absl::string_view token : absl::StrSplit(l, ' ', absl::SkipWhitespace())) {
      double v;
      if (!absl::SimpleAtod(token, &v)) v = std::nan("");
      if (axis < 3 && (!std::isfinite(v) || v <= 0.0)) return BadSpacing(path, axis, v);
      ++axis;
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckRawSpacing(const std::string& path) {
  if (absl::EndsWithIgnoreCase(path, ".nii") || absl::EndsWithIgnoreCase(path, ".nii.gz")) {
    return CheckNifti(path);
  }
  if (absl::EndsWithIgnoreCase(path, ".nrrd") || absl::EndsWithIgnoreCase(path, ".nhdr")) {
    return CheckTextHeader(path, "spacings");
  }
  if (absl::EndsWithIgnoreCase(path, ".mha") || absl::EndsWithIgnoreCase(path, ".mhd")) {
    return CheckTextHeader(path, "ElementSpacing");
  }
  return absl::OkStatus();
}

}  // namespace mmt
