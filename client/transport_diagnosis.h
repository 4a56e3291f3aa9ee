// Why a connection to a server failed, in words a user can act on, and whether retrying helps.
//
// gRPC reports a failed TLS handshake, and a plaintext client talking to a TLS server, as
// UNAVAILABLE ("failed to connect to all addresses ... Socket closed"), the code it also uses
// for a server that is restarting: a client that retries those waits for nothing and then
// leaves the user to guess. These are permanent: the certificate will not verify next time,
// the server will not stop speaking TLS.
#ifndef MMT_CLIENT_TRANSPORT_DIAGNOSIS_H_
#define MMT_CLIENT_TRANSPORT_DIAGNOSIS_H_

#include <optional>
#include <string>

#include "absl/status/status.h"

namespace mmt {

// For an UNAVAILABLE call to `server` (host:port) with message `message`: FailedPrecondition
// explaining a TLS failure (certificate verification, handshake) or, for a plaintext client
// (`tls` false), a server that answers in TLS ("use --tls"); nullopt when the failure is
// none of these (then it may be transient). May connect once to `server` to find out.
std::optional<absl::Status> DiagnoseTransportFailure(const std::string& server, bool tls,
                                                     const std::string& message);

// Whether the server at host:port answers a TLS ClientHello in TLS (a handshake or an alert
// record), within `timeout_ms`. False when it cannot be reached or answers otherwise.
bool ServerSpeaksTls(const std::string& server, int timeout_ms = 2000);

}  // namespace mmt

#endif  // MMT_CLIENT_TRANSPORT_DIAGNOSIS_H_
