// libFuzzer: the image files' completeness check (core/io/data_completeness) on arbitrary
// bytes, written as a file of each supported kind (the first byte picks .nii, .nii.gz, .nrrd,
// .mha, or a .nhdr / .mhd header with the rest as its detached data file). Nothing may crash,
// hang or leak; every answer is OK or a refusal (InvalidArgument, NotFound) that names a file.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>

#include "core/io/data_completeness.h"
#include "tests/fuzz/fuzz_check.h"

namespace {

std::string Dir() {
  static const std::string dir = [] {
    char name[] = "/tmp/mmt-image-fuzz-XXXXXX";
    const char* made = mkdtemp(name);
    return std::string(made != nullptr ? made : "/tmp");
  }();
  return dir;
}

void Write(const std::string& path, const uint8_t* data, size_t size) {
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kKinds[] = {".nii", ".nii.gz", ".nrrd", ".mha", ".nhdr", ".mhd"};
  const int kind = data[0] % 6;
  const std::string path = Dir() + "/input" + kKinds[kind];
  ++data;
  --size;
  if (kind >= 4) {
    // A header naming the data file "data", then the data: split at the first NUL.
    size_t split = 0;
    while (split < size && data[split] != 0) ++split;
    Write(path, data, split);
    const size_t rest = split < size ? split + 1 : size;
    Write(Dir() + "/data", data + rest, size - rest);
  } else {
    Write(path, data, size);
  }
  const absl::Status s = mmt::CheckImageDataComplete(path);
  MMT_FUZZ_CHECK(s.ok() || s.code() == absl::StatusCode::kInvalidArgument ||
                     s.code() == absl::StatusCode::kNotFound ||
                     s.code() == absl::StatusCode::kResourceExhausted,
                 s.ToString());
  MMT_FUZZ_CHECK(s.ok() || s.message().find('\'') != std::string::npos ||
                     s.code() != absl::StatusCode::kInvalidArgument,
                 s.ToString());
  std::remove(path.c_str());
  return 0;
}
