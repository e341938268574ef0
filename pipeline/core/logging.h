#pragma once

// Logging goes through spdlog loggers named by subsystem ("pipeline", "drivers", "daemon", ...),
// all writing to stderr with one pattern. Thread-safe.

#include <memory>
#include <string>
#include <string_view>

#include <spdlog/spdlog.h>

#include "pipeline/core/error.h"

namespace microvol::log {

// Returns the logger for a subsystem, creating it on first use.
std::shared_ptr<spdlog::logger> get(const std::string& subsystem);

// Sets the level of every microvol logger: "trace", "debug", "info", "warn", "error", "off".
Status setLevel(std::string_view level);

}  // namespace microvol::log
