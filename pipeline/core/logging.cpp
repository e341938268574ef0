#include "pipeline/core/logging.h"

#include <mutex>

#include <spdlog/sinks/stdout_color_sinks.h>

namespace microvol::log {

namespace {

std::mutex& creationMutex() {
    static std::mutex mutex;
    return mutex;
}

}  // namespace

std::shared_ptr<spdlog::logger> get(const std::string& subsystem) {
    // spdlog's registry is thread-safe, but get-then-create is not atomic as a pair.
    std::lock_guard lock(creationMutex());
    if (auto existing = spdlog::get(subsystem)) {
        return existing;
    }
    auto logger = spdlog::stderr_color_mt(subsystem);
    logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ [%n] %v");
    return logger;
}

Status setLevel(std::string_view level) {
    const auto parsed = spdlog::level::from_str(std::string(level));
    // from_str maps anything unknown to "off"; only accept "off" when it was asked for.
    if (parsed == spdlog::level::off && level != "off") {
        return fail(ErrorCode::InvalidArgument,
                    "log level '{}' is unknown (valid: trace, debug, info, warn, error, off)",
                    level);
    }
    spdlog::set_level(parsed);
    return {};
}

}  // namespace microvol::log
