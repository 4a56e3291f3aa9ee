#include "core/io/output_file.h"

#include <cerrno>

#include "absl/strings/str_format.h"

namespace mmt {

namespace {
constexpr size_t kBufferSize = size_t{1} << 20;
}

OutputFile::~OutputFile() {
  if (file_ != nullptr) std::fclose(file_);
}

absl::Status OutputFile::Open(const std::string& path) {
  path_ = path;
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) {
    return absl::PermissionDeniedError(
        absl::StrFormat("cannot write '%s': %s", path, std::strerror(errno)));
  }
  buffer_.resize(kBufferSize);
  return absl::OkStatus();
}

void OutputFile::Flush() {
  if (used_ > 0 && !failed_ && std::fwrite(buffer_.data(), 1, used_, file_) != used_) {
    failed_ = true;
    error_ = errno;
  }
  used_ = 0;
}

void OutputFile::Write(const void* data, size_t bytes) {
  if (used_ + bytes > buffer_.size()) {
    Flush();
    if (bytes > buffer_.size()) {
      if (!failed_ && std::fwrite(data, 1, bytes, file_) != bytes) {
        failed_ = true;
        error_ = errno;
      }
      return;
    }
  }
  std::memcpy(buffer_.data() + used_, data, bytes);
  used_ += bytes;
}

void OutputFile::Number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  Write(buf, r.ptr - buf);
}

void OutputFile::Number(int64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  Write(buf, r.ptr - buf);
}

absl::Status OutputFile::Close() {
  Flush();
  if (file_ != nullptr) {
    if (std::fclose(file_) != 0 && !failed_) {
      failed_ = true;
      error_ = errno;
    }
    file_ = nullptr;
  }
  if (failed_) {
    return absl::UnavailableError(
        absl::StrFormat("cannot write '%s': %s", path_, std::strerror(error_)));
  }
  return absl::OkStatus();
}

}  // namespace mmt
