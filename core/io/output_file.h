// A buffered binary/text output file that reports failures as Status.
#ifndef MMT_CORE_IO_OUTPUT_FILE_H_
#define MMT_CORE_IO_OUTPUT_FILE_H_

#include <bit>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"

namespace mmt {

class OutputFile {
 public:
  OutputFile() = default;
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  absl::Status Open(const std::string& path);
  // Flushes and closes; the first write or close error, if any.
  absl::Status Close();

  void Write(const void* data, size_t bytes);
  void Text(std::string_view s) { Write(s.data(), s.size()); }
  // Shortest decimal that reads back to exactly `v`.
  void Number(double v);
  void Number(int64_t v);
  void Number(int32_t v) { Number(static_cast<int64_t>(v)); }
  void Number(size_t v) { Number(static_cast<int64_t>(v)); }
  template <typename T>
  void Little(T v) {
    static_assert(std::endian::native == std::endian::little);
    Write(&v, sizeof(T));
  }
  template <typename T>
  void Big(T v) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    Write(b, sizeof(T));
  }

 private:
  void Flush();
  std::FILE* file_ = nullptr;
  std::string path_;
  std::vector<char> buffer_;
  size_t used_ = 0;
  bool failed_ = false;
  int error_ = 0;
};

}  // namespace mmt

#endif  // MMT_CORE_IO_OUTPUT_FILE_H_
