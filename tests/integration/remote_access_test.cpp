// Remote access through the real microvold: a TLS listener on 127.0.0.1 with a certificate made
// here by the openssl tool, tokens hashed by sha256sum (not by microvol's code), and the real
// gRPC client and CLI. The happy path for each role, every refusal, plaintext TCP refused at
// startup, and the Unix socket unaffected.

#include <fstream>

#include <gtest/gtest.h>

#include "tests/support/daemon_process.h"
#include "tests/support/remote_clients.h"
#include "tests/support/scratch.h"

namespace microvol {
namespace {

namespace fs = std::filesystem;
using testing::Daemon;

constexpr const char* kOperatorToken = "operator-token-7f3a9c";
constexpr const char* kViewerToken = "viewer-token-51b2e8";
constexpr const char* kSecondOperatorToken = "operator-token-c04d11";

std::string readFile(const fs::path& file) {
    std::ifstream in(file);
    return {std::istreambuf_iterator<char>(in), {}};
}

class RemoteAccessTest : public ::testing::Test {
  protected:
    void SetUp() override {
        if (testing::runCommand("openssl version").exitCode != 0) {
            GTEST_SKIP() << "the openssl tool is not installed (scripts/setup.sh installs it)";
        }
        const std::string d = dir_.path().string();
        const auto made = testing::makeTestCertificates(d);
        ASSERT_EQ(made.exitCode, 0) << made.output;
        std::ofstream(dir_.path() / "tokens.yaml")
            << "tokens:\n"
            << testing::tokenEntry("microscope-pc", "operator", kOperatorToken)
            << testing::tokenEntry("render-node", "viewer", kViewerToken)
            << testing::tokenEntry("bench-pc", "operator", kSecondOperatorToken);
        std::ofstream(dir_.path() / "viewer.token") << kViewerToken << "\n";
        port_ = testing::freePort();
        std::ofstream(dir_.path() / "microvold.yaml") << "tcp_listen: 127.0.0.1:" << port_ << "\n"
                                                      << "tls_cert: " << d << "/server.pem\n"
                                                      << "tls_key: " << d << "/server.key\n"
                                                      << "token_file: " << d << "/tokens.yaml\n";
    }

    // A TLS client of the daemon's TCP listener, trusting the test CA.
    std::unique_ptr<v1::Microvol::Stub> remoteStub() {
        grpc::SslCredentialsOptions tls;
        tls.pem_root_certs = readFile(dir_.path() / "ca.pem");
        auto channel =
            grpc::CreateChannel("127.0.0.1:" + std::to_string(port_), grpc::SslCredentials(tls));
        return v1::Microvol::NewStub(channel);
    }
    // A session on the sample series' replay camera.
    static v1::CreateSessionRequest replaySession(const std::string& specimen) {
        v1::CreateSessionRequest create;
        create.set_specimen(specimen);
        create.set_pixel_size_um(4);
        create.set_default_thickness_um(50);
        create.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
        return create;
    }
    static std::unique_ptr<grpc::ClientContext> withToken(const std::string& token,
                                                          const std::string& client = "") {
        auto c = testing::context();
        if (!token.empty()) {
            c->AddMetadata("authorization", "Bearer " + token);
        }
        if (!client.empty()) {
            c->AddMetadata("microvol-client", client);
        }
        return c;
    }

    testing::ScratchDir dir_{"microvol-remote"};
    int port_ = 0;
};

TEST_F(RemoteAccessTest, TokensAndRolesOverTls) {
    Daemon daemon(dir_.path(), dir_.path() / "microvold.yaml");
    ASSERT_TRUE(daemon.ready());
    auto remote = remoteStub();

    // Operator: may create a session and capture into it.
    const v1::CreateSessionRequest create = replaySession("remote");
    v1::Session session;
    const auto created = remote->CreateSession(withToken(kOperatorToken).get(), create, &session);
    ASSERT_TRUE(created.ok()) << created.error_message();
    v1::CaptureSliceRequest capture;
    capture.set_session_id(session.id());
    v1::Slice slice;
    const auto captured = remote->CaptureSlice(withToken(kOperatorToken).get(), capture, &slice);
    EXPECT_TRUE(captured.ok()) << captured.error_message();

    // Viewer: may list and read, may not capture or change sessions.
    v1::ListSessionsResponse sessions;
    const auto listed = remote->ListSessions(withToken(kViewerToken).get(), {}, &sessions);
    ASSERT_TRUE(listed.ok()) << listed.error_message();
    EXPECT_EQ(sessions.sessions_size(), 1);
    const auto refused = remote->CaptureSlice(withToken(kViewerToken).get(), capture, &slice);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_NE(refused.error_message().find(
                  "token 'render-node' (viewer) may not call CaptureSlice: it needs the operator"),
              std::string::npos)
        << refused.error_message();
    const auto noSession = remote->CreateSession(withToken(kViewerToken).get(), create, &session);
    EXPECT_EQ(noSession.error_code(), grpc::StatusCode::PERMISSION_DENIED);

    // No token, an unknown token: UNAUTHENTICATED.
    v1::ServerInfo info;
    const auto missing = remote->GetServerInfo(withToken("").get(), {}, &info);
    EXPECT_EQ(missing.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_NE(missing.error_message().find("a bearer token is required"), std::string::npos)
        << missing.error_message();
    const auto wrong = remote->GetServerInfo(withToken("guessed-token").get(), {}, &info);
    EXPECT_EQ(wrong.error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(wrong.error_message(), "microvold: unknown token");

    // The Unix socket is unaffected: no token needed.
    EXPECT_TRUE(daemon.stub().GetServerInfo(testing::context().get(), {}, &info).ok());

    // The CLI over TLS with the viewer's token file: it can list, not capture.
    const std::string cli = std::string(MICROVOL_CLI) +
                            " --address 127.0.0.1:" + std::to_string(port_) + " --token-file " +
                            (dir_.path() / "viewer.token").string() + " --ca " +
                            (dir_.path() / "ca.pem").string();
    const auto cliList = testing::runCommand(cli + " session list");
    EXPECT_EQ(cliList.exitCode, 0) << cliList.output;
    EXPECT_NE(cliList.output.find("\"specimen\":\"remote\""), std::string::npos) << cliList.output;
    const auto cliCapture = testing::runCommand(cli + " capture --session " +
                                                std::to_string(session.id()) + " --thickness 50");
    EXPECT_NE(cliCapture.exitCode, 0);
    EXPECT_NE(cliCapture.output.find("needs the operator role"), std::string::npos)
        << cliCapture.output;
    // The Python client over TLS with a token.
    if (testing::runCommand("/usr/bin/python3 -c 'import grpc'").exitCode == 0) {
        const auto py = testing::runCommand(
            "PYTHONPATH=" MICROVOL_PYTHON_PATH
            " /usr/bin/python3 -c \"import grpc; "
            "from microvol_client import Client; "
            "c = Client('127.0.0.1:" +
            std::to_string(port_) + "', token='" + kViewerToken + "', ca='" +
            (dir_.path() / "ca.pem").string() +
            "'); print(c.info()['api_version'], len(c.sessions())); "
            "bad = Client('127.0.0.1:" +
            std::to_string(port_) + "', token='nope', ca='" + (dir_.path() / "ca.pem").string() +
            "')\ntry:\n    bad.info()\nexcept grpc.RpcError as e:\n    print(e.code().name)\"");
        EXPECT_EQ(py.exitCode, 0) << py.output;
        EXPECT_NE(py.output.find("v1 1"), std::string::npos) << py.output;
        EXPECT_NE(py.output.find("UNAUTHENTICATED"), std::string::npos) << py.output;
    }
    const auto noToken = testing::runCommand(
        std::string(MICROVOL_CLI) + " --address 127.0.0.1:" + std::to_string(port_) + " info");
    EXPECT_NE(noToken.exitCode, 0);
    EXPECT_NE(noToken.output.find("--address needs --token-file"), std::string::npos)
        << noToken.output;
}

// Purpose: the capture lease belongs to who the connection proves the client is, not to the
// name it gives itself. A second operator token, and a local client on the Unix socket, both
// calling themselves by the holder's name, are refused naming the holder's token; the holder
// captures on. Example failure: any client taking over a running capture by sending
// "microvol-client: <the holder's name>".
TEST_F(RemoteAccessTest, LeasesFollowTheProvenIdentity) {
    Daemon daemon(dir_.path(), dir_.path() / "microvold.yaml");
    ASSERT_TRUE(daemon.ready());
    auto remote = remoteStub();
    const v1::CreateSessionRequest create = replaySession("leases");
    v1::Session session;
    ASSERT_TRUE(remote->CreateSession(withToken(kOperatorToken).get(), create, &session).ok());
    v1::CaptureSliceRequest capture;
    capture.set_session_id(session.id());
    v1::Slice slice;
    const auto held =
        remote->CaptureSlice(withToken(kOperatorToken, "station-a").get(), capture, &slice);
    ASSERT_TRUE(held.ok()) << held.error_message();

    const auto impostor =
        remote->CaptureSlice(withToken(kSecondOperatorToken, "station-a").get(), capture, &slice);
    EXPECT_EQ(impostor.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(impostor.error_message().find("'station-a' (token microscope-pc)"), std::string::npos)
        << impostor.error_message();

    auto local = testing::context();
    local->AddMetadata("microvol-client", "station-a");
    const auto localImpostor = daemon.stub().CaptureSlice(local.get(), capture, &slice);
    EXPECT_EQ(localImpostor.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(localImpostor.error_message().find("(token microscope-pc)"), std::string::npos)
        << localImpostor.error_message();

    EXPECT_TRUE(
        remote->CaptureSlice(withToken(kOperatorToken, "station-a").get(), capture, &slice).ok());
    EXPECT_EQ(slice.index(), 1);
}

// Purpose: on the Unix socket the identity is the connecting process's uid as the kernel reports
// it (SO_PEERCRED). A process of another user (nobody), allowed onto the socket, calling itself
// by the holder's name, is refused naming the holder's uid. Needs root (to run as another user);
// skipped otherwise.
TEST_F(RemoteAccessTest, UnixSocketLeasesFollowTheUid) {
    if (::geteuid() != 0) {
        GTEST_SKIP() << "needs root to run a client as another user";
    }
    const std::string asNobody = "setpriv --reuid=65534 --regid=65534 --clear-groups ";
    if (testing::runCommand(asNobody + MICROVOL_CLI + " --help").exitCode != 0) {
        GTEST_SKIP() << "user nobody cannot run " << MICROVOL_CLI << " here (setpriv missing, or "
                     << "the build directory is not open to other users)";
    }
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const fs::path socket = dir_.path() / "microvold.sock";
    fs::permissions(socket, fs::perms(0666));  // let nobody in (the default is the daemon's group)
    fs::permissions(dir_.path(), fs::perms(0755));
    const v1::CreateSessionRequest create = replaySession("uids");
    v1::Session session;
    ASSERT_TRUE(daemon.stub().CreateSession(testing::context().get(), create, &session).ok());
    auto holder = testing::context();
    holder->AddMetadata("microvol-client", "station-a");
    v1::CaptureSliceRequest capture;
    capture.set_session_id(session.id());
    v1::Slice slice;
    ASSERT_TRUE(daemon.stub().CaptureSlice(holder.get(), capture, &slice).ok());
    const auto other = testing::runCommand(
        asNobody + MICROVOL_CLI + " --socket " + socket.string() +
        " --client station-a capture --thickness 50 --session " + std::to_string(session.id()));
    EXPECT_NE(other.exitCode, 0) << other.output;
    EXPECT_NE(other.output.find("'station-a' (uid 0 (root))"), std::string::npos) << other.output;
}

TEST_F(RemoteAccessTest, PlaintextTcpIsRefusedAtStartup) {
    std::ofstream(dir_.path() / "plain.yaml")
        << "tcp_listen: 127.0.0.1:" << port_ << "\n"
        << "token_file: " << (dir_.path() / "tokens.yaml") << "\n";
    const auto run = testing::runCommand(std::string(MICROVOLD) + " --config " +
                                         (dir_.path() / "plain.yaml").string() + " --data-dir " +
                                         dir_.path().string() + " --check-config");
    EXPECT_NE(run.exitCode, 0);
    EXPECT_NE(run.output.find("tcp_listen needs tls_cert and tls_key: microvold refuses plaintext "
                              "TCP"),
              std::string::npos)
        << run.output;
    std::ofstream(dir_.path() / "bad-tokens.yaml")
        << "tokens:\n  - name: x\n    role: admin\n    sha256: " << std::string(64, 'a') << "\n";
    std::ofstream(dir_.path() / "bad.yaml")
        << "tcp_listen: 127.0.0.1:" << port_ << "\ntls_cert: " << (dir_.path() / "server.pem")
        << "\ntls_key: " << (dir_.path() / "server.key")
        << "\ntoken_file: " << (dir_.path() / "bad-tokens.yaml") << "\n";
    const auto badRole = testing::runCommand(std::string(MICROVOLD) + " --config " +
                                             (dir_.path() / "bad.yaml").string() + " --data-dir " +
                                             dir_.path().string());
    EXPECT_NE(badRole.exitCode, 0);
    EXPECT_NE(badRole.output.find("role must be viewer or operator, got 'admin'"),
              std::string::npos)
        << badRole.output;
    // A role given as a mapping: an error naming it and exit 2, not an abort.
    std::ofstream(dir_.path() / "bad-tokens.yaml")
        << "tokens:\n  - name: x\n    role: {operator: 1}\n    sha256: " << std::string(64, 'a')
        << "\n";
    const auto mappedRole = testing::runCommand(std::string(MICROVOLD) + " --config " +
                                                (dir_.path() / "bad.yaml").string() +
                                                " --data-dir " + dir_.path().string());
    EXPECT_EQ(mappedRole.exitCode, 2) << mappedRole.output;
    EXPECT_NE(mappedRole.output.find("role must be a plain string"), std::string::npos)
        << mappedRole.output;
}

}  // namespace
}  // namespace microvol
