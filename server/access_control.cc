#include "server/access_control.h"

#include <fstream>
#include <sstream>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/strings/strip.h"

namespace mmt {

absl::StatusOr<std::unique_ptr<TokenTable>> TokenTable::Load(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrFormat("cannot read the token file '%s'", path));
  auto table = std::make_unique<TokenTable>();
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream fields(line);
    std::string token, name, rest;
    int quota = 0;
    if (!(fields >> token)) continue;  // blank
    if (!(fields >> name >> quota) || (fields >> rest) || quota < 1) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s:%d: expected 'TOKEN USER QUOTA' with a quota of 1 or more", path, number));
    }
    if (!table->by_token_.emplace(token, User{name, quota}).second) {
      return absl::InvalidArgumentError(absl::StrFormat("%s:%d: the token repeats", path, number));
    }
  }
  if (table->by_token_.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("the token file '%s' holds no token", path));
  }
  return table;
}

absl::StatusOr<const User*> TokenTable::Authenticate(std::string_view authorization) const {
  if (authorization.empty()) {
    return absl::UnauthenticatedError("this server needs a bearer token (--token)");
  }
  absl::string_view token(authorization.data(), authorization.size());
  if (!absl::ConsumePrefix(&token, "Bearer ") || token.empty()) {
    return absl::UnauthenticatedError("the authorization header must be 'Bearer TOKEN'");
  }
  const auto it = by_token_.find(token);
  if (it == by_token_.end()) return absl::UnauthenticatedError("the bearer token is not known here");
  return &it->second;
}

absl::Status UserQuotas::Acquire(const User& user) {
  std::lock_guard<std::mutex> lock(mu_);
  int& n = in_flight_[user.name];
  if (n >= user.quota) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "user %s has %d calls in flight, their quota; retry when one ends", user.name, n));
  }
  ++n;
  return absl::OkStatus();
}

void UserQuotas::Release(const User& user) {
  std::lock_guard<std::mutex> lock(mu_);
  --in_flight_[user.name];
}

}  // namespace mmt
