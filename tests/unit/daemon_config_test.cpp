#include "daemon/config/daemon_config.h"

#include <gtest/gtest.h>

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
    EXPECT_EQ(config->tcpListen, "");  // remote access is off by default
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
    EXPECT_EQ(unknown.error().message(),
              "test.yaml: unknown key 'sokcet' (known: data_dir, socket, log_level, "
              "render_threads, render_backlog, capture_backlog, processing_queue, tcp_listen, "
              "tls_cert, tls_key, token_file)");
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

}  // namespace
}  // namespace microvol::daemon
