#pragma once

// microvold's configuration (config/microvold.yaml documents every key). Strict: an unknown key,
// a wrong type or a malformed file is an error naming the file and the key.

#include <filesystem>
#include <string>

#include "pipeline/core/error.h"

namespace microvol::daemon {

struct DaemonConfig {
    std::string dataDir;
    std::string socket;  // empty: <dataDir>/microvold.sock
    std::string logLevel = "info";
};

Result<DaemonConfig> loadConfig(const std::filesystem::path& file);
// The same from YAML text; `source` names it in errors.
Result<DaemonConfig> parseConfig(const std::string& yaml, const std::string& source);

}  // namespace microvol::daemon
