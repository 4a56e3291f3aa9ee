#include "core/io/flag_file.h"

#include <fstream>
#include <sstream>

#include "absl/strings/str_format.h"

namespace mmt {

absl::StatusOr<std::string> ReadFlagFile(const std::string& path, const char* flag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrFormat("%s: cannot read '%s'", flag, path));
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace mmt
