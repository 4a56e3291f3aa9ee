#include "core/io/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "absl/strings/str_format.h"

namespace mmt {

absl::Status WriteFileAtomically(
    const std::string& path, const std::function<absl::Status(const std::string& temp_path)>& write) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  fs::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return absl::NotFoundError(
        absl::StrFormat("cannot write '%s': directory '%s' does not exist", path, dir.string()));
  }
  if (fs::is_directory(target, ec)) {
    return absl::InvalidArgumentError(absl::StrFormat("cannot write '%s': it is a directory", path));
  }
  if (access(dir.c_str(), W_OK) != 0) {
    return absl::PermissionDeniedError(absl::StrFormat(
        "cannot write '%s': directory '%s' is not writable", path, dir.string()));
  }
  // ".name.tmp-PID-N.ext": hidden, unique, and with the target's extension(s) so writers that
  // pick a format by extension (ITK) see the right one.
  static std::atomic<int> counter{0};
  const std::string name = target.filename().string();
  const size_t dot = name.find('.', 1);
  const std::string stem = dot == std::string::npos ? name : name.substr(0, dot);
  const std::string ext = dot == std::string::npos ? "" : name.substr(dot);
  const fs::path temp =
      dir / absl::StrFormat(".%s.tmp-%d-%d%s", stem, static_cast<int>(getpid()), counter++, ext);
  absl::Status status = write(temp.string());
  if (status.ok()) {
    fs::rename(temp, target, ec);
    if (ec) {
      status = absl::UnavailableError(
          absl::StrFormat("cannot write '%s': %s", path, ec.message()));
    }
  }
  if (!status.ok()) fs::remove(temp, ec);
  return status;
}

}  // namespace mmt
