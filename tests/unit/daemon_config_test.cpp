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
}

TEST(DaemonConfig, StrictAboutKeysTypesAndSyntax) {
    auto unknown = parseConfig("data_dir: /x\nsokcet: /y\n", "test.yaml");
    ASSERT_FALSE(unknown);
    EXPECT_EQ(unknown.error().message(),
              "test.yaml: unknown key 'sokcet' (known: data_dir, socket, log_level)");
    auto type = parseConfig("data_dir: [1, 2]\n", "test.yaml");
    ASSERT_FALSE(type);
    EXPECT_EQ(type.error().message(), "test.yaml: 'data_dir' must be a string");
    auto malformed = parseConfig("data_dir: [unclosed\n", "test.yaml");
    ASSERT_FALSE(malformed);
    EXPECT_NE(malformed.error().message().find("malformed YAML"), std::string::npos);
    EXPECT_FALSE(parseConfig("- a list\n", "test.yaml"));
    auto empty = parseConfig("", "test.yaml");
    ASSERT_TRUE(empty);
    EXPECT_EQ(empty->logLevel, "info");
    EXPECT_EQ(loadConfig("/nonexistent.yaml").error().code(), ErrorCode::NotFound);
}

}  // namespace
}  // namespace microvol::daemon
