// Files that flags name (TLS PEM files, tokens), read whole, for the server and the client.
#ifndef MMT_CORE_IO_FLAG_FILE_H_
#define MMT_CORE_IO_FLAG_FILE_H_

#include <string>

#include "absl/status/statusor.h"

namespace mmt {

// The bytes of `path`; NotFound naming `flag` ("--tls-cert: cannot read 'x.pem'").
absl::StatusOr<std::string> ReadFlagFile(const std::string& path, const char* flag);

}  // namespace mmt

#endif  // MMT_CORE_IO_FLAG_FILE_H_
