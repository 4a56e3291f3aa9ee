// Files that appear complete or not at all.
#ifndef MMT_CORE_IO_ATOMIC_FILE_H_
#define MMT_CORE_IO_ATOMIC_FILE_H_

#include <functional>
#include <string>

#include "absl/status/status.h"

namespace mmt {

// Calls `write(temp_path)` with a temporary path next to `path` (same directory, same
// extension), then renames it to `path`. On failure the temporary file is removed and `path`
// is left as it was. Fails first, with a message naming `path`, when its directory does not
// exist or is not writable.
absl::Status WriteFileAtomically(const std::string& path,
                                 const std::function<absl::Status(const std::string& temp_path)>& write);

}  // namespace mmt

#endif  // MMT_CORE_IO_ATOMIC_FILE_H_
