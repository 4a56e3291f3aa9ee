// A shared server: TLS (certificates made here with openssl), client certificates, bearer
// tokens and per-user quotas. A missing or wrong token is UNAUTHENTICATED; a user over their
// quota is RESOURCE_EXHAUSTED while other users are served.
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "client/remote_mesh.h"
#include "core/grid/phantom.h"
#include "gtest/gtest.h"
#include "mmt/v1/mesh_service.grpc.pb.h"
#include "proto/request_messages.h"
#include "server/mesh_server.h"
#include "spdlog/sinks/null_sink.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

class Security : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::MakeTempDir("security"));
    const std::string d = *dir_;
    // A CA, a server certificate for 127.0.0.1 and localhost, a client certificate.
    const std::string key = " -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
    const std::string script =
        "cd " + d + " && openssl req -x509" + key + " -keyout ca.key -out ca.pem -days 2 -subj /CN=mmt-test-ca" +
        " && openssl req" + key + " -keyout server.key -out server.csr -subj /CN=localhost" +
        " && printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\\n' > server.ext" +
        " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem"
        " -days 2 -extfile server.ext" +
        " && openssl req" + key + " -keyout client.key -out client.csr -subj /CN=mmt-test-client" +
        " && openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem -days 2" +
        " && printf 'alice-secret alice 1\\nbob-secret bob 2\\n# comment\\n' > tokens.txt";
    have_openssl_ = std::system(("(" + script + ") >/dev/null 2>&1").c_str()) == 0;
    volume_ = new LabelVolume(SpheresPhantom(24, 3).value());
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete volume_;
  }
  void SetUp() override {
    if (!have_openssl_) GTEST_SKIP() << "openssl is not installed";
  }

  static std::string Read(const std::string& name) { return testing::ReadFileBytes(*dir_ + "/" + name); }

  std::unique_ptr<MeshServer> Start(bool tls, bool client_ca, bool tokens) {
    ServerOptions o;
    o.listen = "127.0.0.1:0";
    o.workers = 2;
    o.max_queue = 4;
    o.log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
    if (tls) {
      o.tls_cert = *dir_ + "/server.pem";
      o.tls_key = *dir_ + "/server.key";
    }
    if (client_ca) o.tls_client_ca = *dir_ + "/ca.pem";
    if (tokens) o.tokens_file = *dir_ + "/tokens.txt";
    absl::StatusOr<std::unique_ptr<MeshServer>> s = MeshServer::Start(o);
    EXPECT_TRUE(s.ok()) << s.status();
    return std::move(s).value();
  }

  RemoteOptions Client(const MeshServer& server, bool tls, const std::string& token = "") {
    RemoteOptions o;
    o.server = "127.0.0.1:" + std::to_string(server.port());
    o.retries = 0;
    o.deadline_s = 30;
    o.tls = tls;
    if (tls) o.tls_ca = Read("ca.pem");
    o.token = token;
    return o;
  }

  absl::Status Mesh(const RemoteOptions& o) {
    MeshJobOptions job;
    job.mesh.surface = true;
    return MeshRemotely(*volume_, job, o, nullptr, nullptr).status();
  }

  static std::string* dir_;
  static bool have_openssl_;
  static LabelVolume* volume_;
};
std::string* Security::dir_ = nullptr;
bool Security::have_openssl_ = false;
LabelVolume* Security::volume_ = nullptr;

TEST_F(Security, TlsServesTlsClientsOnly) {
  auto server = Start(true, false, false);
  EXPECT_TRUE(Mesh(Client(*server, true)).ok());
  // Permanent failures, not retried (retries 4 would take seconds), each saying what to do.
  RemoteOptions plain = Client(*server, false);
  plain.retries = 4;
  const absl::Status p = Mesh(plain);
  EXPECT_EQ(p.code(), absl::StatusCode::kFailedPrecondition) << p;
  EXPECT_NE(p.message().find("the server speaks TLS: use --tls"), std::string::npos) << p;
  RemoteOptions wrong_ca = Client(*server, true);
  wrong_ca.tls_ca = Read("client.pem");  // not a CA
  wrong_ca.retries = 4;
  const absl::Status w = Mesh(wrong_ca);
  EXPECT_EQ(w.code(), absl::StatusCode::kFailedPrecondition) << w;
  EXPECT_NE(w.message().find("certificate"), std::string::npos) << w;
  EXPECT_NE(w.message().find("--tls-ca"), std::string::npos) << w;
}

TEST_F(Security, ClientCertificatesWhenAskedFor) {
  auto server = Start(true, true, false);
  const absl::Status no_cert = Mesh(Client(*server, true));
  EXPECT_TRUE(no_cert.code() == absl::StatusCode::kUnavailable ||
              no_cert.code() == absl::StatusCode::kFailedPrecondition)
      << no_cert;
  RemoteOptions with_cert = Client(*server, true);
  with_cert.tls_cert = Read("client.pem");
  with_cert.tls_key = Read("client.key");
  EXPECT_TRUE(Mesh(with_cert).ok());
}

TEST_F(Security, TokensAndQuotas) {
  auto server = Start(true, false, true);
  absl::Status s = Mesh(Client(*server, true));
  EXPECT_EQ(s.code(), absl::StatusCode::kUnauthenticated) << s;
  s = Mesh(Client(*server, true, "guess"));
  EXPECT_EQ(s.code(), absl::StatusCode::kUnauthenticated) << s;
  EXPECT_TRUE(Mesh(Client(*server, true, "alice-secret")).ok());

  // Alice holds her one call open (header, no slices); her second is refused, Bob is served.
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = Read("ca.pem");
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(server->port()), grpc::SslCredentials(ssl));
  auto stub = v1::MeshService::NewStub(channel);
  grpc::ClientContext held;
  held.AddMetadata("authorization", "Bearer alice-secret");
  auto stream = stub->Mesh(&held);
  VolumeRequest r;
  r.geometry = volume_->geometry();
  r.type = volume_->type();
  r.job.mesh.surface = true;
  v1::MeshRequest header;
  *header.mutable_header() = MakeVolumeHeader(r);
  ASSERT_TRUE(stream->Write(header));
  for (int i = 0; i < 200 && server->active_calls() < 1; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  s = Mesh(Client(*server, true, "alice-secret"));
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_NE(s.message().find("quota"), std::string::npos) << s;
  EXPECT_TRUE(Mesh(Client(*server, true, "bob-secret")).ok());
  held.TryCancel();
  stream->Finish().IgnoreError();
}

TEST_F(Security, BadTokenFilesAreRefusedAtStart) {
  const std::string path = *dir_ + "/bad_tokens.txt";
  std::ofstream(path) << "token-only\n";
  ServerOptions o;
  o.listen = "";
  o.tokens_file = path;
  o.log = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
  absl::StatusOr<std::unique_ptr<MeshServer>> s = MeshServer::Start(o);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find(":1:"), std::string::npos) << s.status();
}

}  // namespace
}  // namespace mmt
