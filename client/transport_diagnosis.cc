#include "client/transport_diagnosis.h"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"

namespace mmt {
namespace {

// A TLS 1.2 ClientHello that any TLS server of today can answer with a ServerHello (ECDHE
// suites with the groups, point formats and signature algorithms they need); a server that
// will not still answers with an alert. Both are TLS records: first byte 0x16 or 0x15, then
// version 3.x. A plaintext HTTP/2 server answers with its SETTINGS frame (0x00 ...) or closes.
constexpr unsigned char kClientHello[] = {
    0x16, 0x03, 0x01, 0x00, 0x55,  // record: handshake, 85 bytes
    0x01, 0x00, 0x00, 0x51,        // ClientHello, 81 bytes
    0x03, 0x03,                    // TLS 1.2
    0x6d, 0x6d, 0x74, 0x20, 0x74, 0x6c, 0x73, 0x20, 0x70, 0x72, 0x6f, 0x62, 0x65, 0x20, 0x30, 0x31,
    0x6d, 0x6d, 0x74, 0x20, 0x74, 0x6c, 0x73, 0x20, 0x70, 0x72, 0x6f, 0x62, 0x65, 0x20, 0x30, 0x32,
    0x00,                                                  // no session id
    0x00, 0x08, 0xc0, 0x2f, 0xc0, 0x30, 0xc0, 0x2b, 0xc0, 0x2c,  // ECDHE-{RSA,ECDSA}-AES-GCM
    0x01, 0x00,                                            // no compression
    0x00, 0x20,                                            // extensions, 32 bytes
    0x00, 0x0a, 0x00, 0x06, 0x00, 0x04, 0x00, 0x1d, 0x00, 0x17,  // groups: x25519, P-256
    0x00, 0x0b, 0x00, 0x02, 0x01, 0x00,                          // point formats: uncompressed
    0x00, 0x0d, 0x00, 0x0c, 0x00, 0x0a, 0x08, 0x04, 0x04, 0x01, 0x04, 0x03, 0x08, 0x05, 0x05, 0x01,
};
static_assert(sizeof(kClientHello) == 5 + 0x55);

bool SplitHostPort(const std::string& server, std::string* host, std::string* port) {
  const size_t colon = server.rfind(':');
  if (colon == std::string::npos || colon + 1 == server.size()) return false;
  *host = server.substr(0, colon);
  *port = server.substr(colon + 1);
  if (host->size() >= 2 && host->front() == '[' && host->back() == ']') {
    *host = host->substr(1, host->size() - 2);
  }
  return !host->empty() && host->find('/') == std::string::npos;
}

}  // namespace

bool ServerSpeaksTls(const std::string& server, int timeout_ms) {
  std::string host, port;
  if (!SplitHostPort(server, &host, &port)) return false;
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), port.c_str(), &hints, &found) != 0) return false;
  bool tls = false;
  for (addrinfo* a = found; a != nullptr && !tls; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK, a->ai_protocol);
    if (fd < 0) continue;
    pollfd p{fd, POLLOUT, 0};
    const bool connected = (connect(fd, a->ai_addr, a->ai_addrlen) == 0 || errno == EINPROGRESS) &&
                           poll(&p, 1, timeout_ms) == 1 && (p.revents & POLLOUT) != 0;
    int error = 0;
    socklen_t n = sizeof(error);
    if (connected && getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &n) == 0 && error == 0 &&
        send(fd, kClientHello, sizeof(kClientHello), MSG_NOSIGNAL) ==
            static_cast<ssize_t>(sizeof(kClientHello))) {
      unsigned char reply[2] = {0, 0};
      size_t got = 0;
      while (got < 2) {
        p = pollfd{fd, POLLIN, 0};
        if (poll(&p, 1, timeout_ms) != 1) break;
        const ssize_t r = recv(fd, reply + got, 2 - got, 0);
        if (r <= 0) break;
        got += static_cast<size_t>(r);
      }
      tls = got == 2 && (reply[0] == 0x15 || reply[0] == 0x16) && reply[1] == 0x03;
    }
    close(fd);
  }
  freeaddrinfo(found);
  return tls;
}

std::optional<absl::Status> DiagnoseTransportFailure(const std::string& server, bool tls,
                                                     const std::string& message) {
  const std::string m = absl::AsciiStrToLower(message);
  if (tls) {
    if (absl::StrContains(m, "certificate_verify_failed") ||
        absl::StrContains(m, "certificate verify failed")) {
      return absl::FailedPreconditionError(absl::StrFormat(
          "TLS: the server's certificate could not be verified (certificate verify failed): "
          "pass the CA that signed it with --tls-ca, or check that the certificate names "
          "%s and has not expired",
          server.substr(0, server.rfind(':'))));
    }
    if (absl::StrContains(m, "wrong_version_number") ||
        absl::StrContains(m, "wrong version number") || absl::StrContains(m, "http_request") ||
        absl::StrContains(m, "packet_length_too_long")) {
      return absl::FailedPreconditionError(
          "TLS: the server does not speak TLS (its answer is not a TLS handshake): drop --tls");
    }
    if (absl::StrContains(m, "handshake") || absl::StrContains(m, "ssl") ||
        absl::StrContains(m, "tls")) {
      if (!ServerSpeaksTls(server)) {
        return absl::FailedPreconditionError(
            "TLS handshake failed: the server does not answer in TLS: drop --tls");
      }
      return absl::FailedPreconditionError(absl::StrFormat(
          "TLS handshake failed (%s): if the server asks for a client certificate, pass "
          "--tls-cert and --tls-key",
          message));
    }
    return std::nullopt;
  }
  // Plaintext: a TLS server closes the connection on the HTTP/2 preface.
  if (ServerSpeaksTls(server)) {
    return absl::FailedPreconditionError(
        "the server speaks TLS: use --tls (and --tls-ca if its certificate is not signed by a "
        "system CA)");
  }
  return std::nullopt;
}

}  // namespace mmt
