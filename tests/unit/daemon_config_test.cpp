#include "daemon/config/daemon_config.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "daemon/config/path_roots.h"

namespace microvol::daemon {
namespace {

TEST(DaemonConfig, TheShippedFileIsValidAndDocumentsEveryKey) {
    auto config = loadConfig(std::string(MICROVOL_SOURCE_DIR) + "/config/microvold.yaml");
    ASSERT_TRUE(config) << config.error().message();
    EXPECT_EQ(config->dataDir, "/var/lib/microvol");
    EXPECT_EQ(config->socket, "");
    EXPECT_EQ(config->logLevel, "info");
    const DaemonConfig defaults;  // the file states the defaults
    EXPECT_EQ(config->renderThreads, defaults.renderThreads);
    EXPECT_EQ(config->renderBacklog, defaults.renderBacklog);
    EXPECT_EQ(config->captureBacklog, defaults.captureBacklog);
    EXPECT_EQ(config->processingQueue, defaults.processingQueue);
    EXPECT_EQ(config->renderMaxGigasamples, defaults.renderMaxGigasamples);
    EXPECT_EQ(config->tcpListen, "");  // remote access is off by default
    EXPECT_EQ(config->webListen, "");  // and so is the browser interface
}

TEST(DaemonConfig, PlainHttpOnlyOnLoopbackAndAlwaysWithTokens) {
    auto local = parseConfig("web_listen: 127.0.0.1:8080\ntoken_file: /t.yaml\n", "test.yaml");
    ASSERT_TRUE(local) << local.error().message();
    EXPECT_EQ(local->webHost, "127.0.0.1");
    EXPECT_EQ(local->webPort, 8080);
    auto v6 = parseConfig("web_listen: '[::1]:0'\ntoken_file: /t.yaml\n", "test.yaml");
    ASSERT_TRUE(v6) << v6.error().message();
    EXPECT_EQ(v6->webHost, "::1");
    EXPECT_EQ(v6->webPort, 0);

    auto exposed = parseConfig("web_listen: 0.0.0.0:8080\ntoken_file: /t.yaml\n", "test.yaml");
    ASSERT_FALSE(exposed);
    EXPECT_NE(exposed.error().message().find("web_listen on 0.0.0.0 needs tls_cert and tls_key"),
              std::string::npos)
        << exposed.error().message();
    auto https = parseConfig(
        "web_listen: 0.0.0.0:8443\ntls_cert: /c.pem\ntls_key: /k.pem\ntoken_file: /t.yaml\n",
        "test.yaml");
    ASSERT_TRUE(https) << https.error().message();

    auto tokenless = parseConfig("web_listen: 127.0.0.1:8080\n", "test.yaml");
    ASSERT_FALSE(tokenless);
    EXPECT_NE(tokenless.error().message().find("web_listen needs token_file"), std::string::npos);
    for (const char* bad : {"8080", "127.0.0.1:", "127.0.0.1:http", "127.0.0.1:65536"}) {
        auto wrong =
            parseConfig(std::string("web_listen: '") + bad + "'\ntoken_file: /t\n", "test.yaml");
        ASSERT_FALSE(wrong) << bad;
        EXPECT_NE(wrong.error().message().find("web_listen"), std::string::npos) << bad;
    }
}

TEST(DaemonConfig, TcpNeedsTlsAndTokens) {
    auto plain = parseConfig("tcp_listen: 0.0.0.0:7443\ntoken_file: /t.yaml\n", "test.yaml");
    ASSERT_FALSE(plain);
    EXPECT_NE(plain.error().message().find("refuses plaintext TCP"), std::string::npos)
        << plain.error().message();
    auto tokenless =
        parseConfig("tcp_listen: 0.0.0.0:7443\ntls_cert: /c.pem\ntls_key: /k.pem\n", "test.yaml");
    ASSERT_FALSE(tokenless);
    EXPECT_NE(tokenless.error().message().find("tcp_listen needs token_file"), std::string::npos);
    auto remote = parseConfig(
        "tcp_listen: 0.0.0.0:7443\ntls_cert: /c.pem\ntls_key: /k.pem\ntoken_file: /t.yaml\n",
        "test.yaml");
    ASSERT_TRUE(remote) << remote.error().message();
    EXPECT_EQ(remote->tcpListen, "0.0.0.0:7443");
    EXPECT_EQ(remote->tokenFile, "/t.yaml");
}

TEST(DaemonConfig, StrictAboutKeysTypesAndSyntax) {
    auto unknown = parseConfig("data_dir: /x\nsokcet: /y\n", "test.yaml");
    ASSERT_FALSE(unknown);
    EXPECT_EQ(
        unknown.error().message(),
        "test.yaml: unknown key 'sokcet' (known: data_dir, socket, log_level, "
        "render_threads, render_backlog, capture_backlog, processing_queue, "
        "render_max_gigasamples, mesh_max_mbytes, volume_memory_mbytes, tcp_listen, tls_cert, "
        "tls_key, token_file, "
        "web_listen, "
        "web_public_zarr, export_roots, "
        "replay_roots)");
    auto bound = parseConfig("render_backlog: 0\n", "test.yaml");
    ASSERT_FALSE(bound);
    EXPECT_EQ(bound.error().message(),
              "test.yaml: 'render_backlog' must be within 1..10000, got 0");
    auto notANumber = parseConfig("render_threads: two\n", "test.yaml");
    ASSERT_FALSE(notANumber);
    EXPECT_EQ(notANumber.error().message(), "test.yaml: 'render_threads' must be an integer");
    auto set = parseConfig("render_threads: 4\nprocessing_queue: 100\n", "test.yaml");
    ASSERT_TRUE(set) << set.error().message();
    EXPECT_EQ(set->renderThreads, 4);
    EXPECT_EQ(set->processingQueue, 100);
    auto type = parseConfig("data_dir: [1, 2]\n", "test.yaml");
    ASSERT_FALSE(type);
    EXPECT_EQ(type.error().message(), "test.yaml: 'data_dir' must be a string");
    auto malformed = parseConfig("data_dir: [unclosed\n", "test.yaml");
    ASSERT_FALSE(malformed);
    EXPECT_NE(malformed.error().message().find("malformed YAML"), std::string::npos);
    EXPECT_FALSE(parseConfig("- a list\n", "test.yaml"));
    // A complex key (YAML's "? " form) is refused, not thrown (was SIGABRT at startup).
    auto complex = parseConfig("? [data_dir]\n: /x\n", "test.yaml");
    ASSERT_FALSE(complex);
    EXPECT_EQ(complex.error().message(), "test.yaml: every key must be a plain name");
    auto empty = parseConfig("", "test.yaml");
    ASSERT_TRUE(empty);
    EXPECT_EQ(empty->logLevel, "info");
    EXPECT_EQ(loadConfig("/nonexistent.yaml").error().code(), ErrorCode::NotFound);
}

TEST(DaemonConfig, RootsAreListsOfAbsoluteDirectories) {
    auto roots = parseConfig("export_roots: [/srv/exports, /mnt/big]\nreplay_roots: [/srv/in]\n",
                             "test.yaml");
    ASSERT_TRUE(roots) << roots.error().message();
    EXPECT_EQ(roots->exportRoots, (std::vector<std::string>{"/srv/exports", "/mnt/big"}));
    EXPECT_EQ(roots->replayRoots, (std::vector<std::string>{"/srv/in"}));
    auto relative = parseConfig("export_roots: [exports]\n", "test.yaml");
    ASSERT_FALSE(relative);
    EXPECT_EQ(relative.error().message(),
              "test.yaml: 'export_roots' entries must be absolute directories, got 'exports'");
    auto scalar = parseConfig("replay_roots: /srv/in\n", "test.yaml");
    ASSERT_FALSE(scalar);
    EXPECT_EQ(scalar.error().message(), "test.yaml: 'replay_roots' must be a list of directories");
}

// A scratch tree: root/ (allowed), root/inside/, root2/ (a sibling whose name extends the
// root's), outside/secret, and root/escape -> outside (a symlink out of the root).
class PathRootsTest : public ::testing::Test {
  protected:
    void SetUp() override {
        base_ = std::filesystem::temp_directory_path() /
                ("microvol-roots-" + std::to_string(::getpid()));
        std::filesystem::remove_all(base_);
        for (const char* dir : {"root/inside", "root2", "outside"}) {
            std::filesystem::create_directories(base_ / dir);
        }
        std::ofstream(base_ / "outside" / "secret") << "private";
        std::filesystem::create_directory_symlink(base_ / "outside", base_ / "root" / "escape");
    }
    void TearDown() override { std::filesystem::remove_all(base_); }
    std::filesystem::path base_;
};

TEST_F(PathRootsTest, OnlyPathsBeneathARootResolve) {
    const PathRoots roots({base_ / "root"});
    auto inside = roots.resolve(base_ / "root" / "inside" / "new.ome.zarr", "export");
    ASSERT_TRUE(inside) << inside.error().message();
    EXPECT_EQ(*inside, base_ / "root" / "inside" / "new.ome.zarr");
    for (const auto& path : {base_ / "root" / ".." / "outside" / "x", base_ / "root2" / "x",
                             base_ / "root" / "escape" / "secret", base_ / "outside" / "secret",
                             std::filesystem::path("/etc/passwd")}) {
        auto refused = roots.resolve(path, "export");
        ASSERT_FALSE(refused) << path;
        EXPECT_EQ(refused.error().code(), ErrorCode::PermissionDenied) << path;
    }
    // The refusal is the same whether the file exists or not: no oracle for other files.
    auto existing = roots.resolve(base_ / "outside" / "secret", "export");
    auto missing = roots.resolve(base_ / "outside" / "absent", "export");
    ASSERT_FALSE(existing);
    ASSERT_FALSE(missing);
    EXPECT_EQ(existing.error().message().substr(existing.error().message().find("' is not")),
              missing.error().message().substr(missing.error().message().find("' is not")));
    EXPECT_NE(existing.error().message().find("is not under the allowed root (" +
                                              (base_ / "root").string() + ")"),
              std::string::npos)
        << existing.error().message();
    auto relative = roots.resolve("relative/x", "export");
    ASSERT_FALSE(relative);
    EXPECT_EQ(relative.error().code(), ErrorCode::InvalidArgument);
}

TEST_F(PathRootsTest, CameraUrisFollowTheirRules) {
    const PathRoots replay({base_ / "root"});
    EXPECT_TRUE(checkCameraUri("replay:" + (base_ / "root" / "inside").string(), replay));
    EXPECT_TRUE(
        checkCameraUri("replay:" + (base_ / "root" / "inside").string() + "?loop=1", replay));
    const auto outside = checkCameraUri("replay:" + (base_ / "outside").string(), replay);
    ASSERT_FALSE(outside);
    EXPECT_EQ(outside.error().code(), ErrorCode::PermissionDenied);
    EXPECT_TRUE(checkCameraUri("v4l2:/dev/video0?source=YUYV", replay));
    const auto device = checkCameraUri("v4l2:/etc/passwd", replay);
    ASSERT_FALSE(device);
    EXPECT_EQ(device.error().message(),
              "camera: a V4L2 camera is a video node /dev/videoN, got '/etc/passwd'");
    EXPECT_TRUE(checkCameraUri("aravis:Fake_1", replay));  // a camera id, not a path
}

}  // namespace
}  // namespace microvol::daemon
