// Who may mesh, and how much at once: bearer tokens mapped to users with concurrency quotas.
#ifndef MMT_SERVER_ACCESS_CONTROL_H_
#define MMT_SERVER_ACCESS_CONTROL_H_

#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace mmt {

struct User {
  std::string name;
  int quota = 1;  // calls in flight at once, at most
};

class TokenTable {
 public:
  // A file of lines "TOKEN USER QUOTA" (blank lines and '#' comments ignored); InvalidArgument
  // naming the line when one is malformed, a token repeats, or a quota is below 1.
  static absl::StatusOr<std::unique_ptr<TokenTable>> Load(const std::string& path);

  // The user whose token an "authorization" header value ("Bearer TOKEN") carries;
  // Unauthenticated when it is missing, malformed or unknown.
  absl::StatusOr<const User*> Authenticate(std::string_view authorization) const;

 private:
  absl::flat_hash_map<std::string, User> by_token_;
};

// Calls in flight per user, against their quotas; safe from any thread.
class UserQuotas {
 public:
  // A slot for `user`, or ResourceExhausted naming their quota.
  absl::Status Acquire(const User& user);
  void Release(const User& user);

 private:
  std::mutex mu_;
  absl::flat_hash_map<std::string, int> in_flight_;
};

}  // namespace mmt

#endif  // MMT_SERVER_ACCESS_CONTROL_H_
