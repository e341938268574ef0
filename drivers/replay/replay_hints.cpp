#include "drivers/replay/replay_hints.h"

#include <cmath>

#include <fmt/format.h>

#include "pipeline/core/json_nesting.h"

namespace microvol::drivers {

Result<ReplayHints> ReplayHints::parse(std::string_view text, const std::string& where) {
    ReplayHints hints;
    hints.where_ = where;
    if (text.empty()) {
        return hints;
    }
    if (auto ok = checkJsonNesting(text, "replay: " + where); !ok) {
        return tl::unexpected(ok.error());
    }
    try {
        hints.sidecar_ = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
        return fail(ErrorCode::InvalidArgument, "replay: {}: malformed JSON: {}", where, e.what());
    }
    // The sidecar's shape first, so that a wrong type is an error naming it, not an exception.
    const nlohmann::json& sidecar = hints.sidecar_;
    if (!sidecar.is_object()) {
        return fail(ErrorCode::InvalidArgument, "replay: {}: must be a JSON object", where);
    }
    for (const char* part : {"default", "files"}) {
        if (sidecar.contains(part) && !sidecar[part].is_object()) {
            return fail(ErrorCode::InvalidArgument, "replay: {}: \"{}\" must be an object", where,
                        part);
        }
    }
    if (sidecar.contains("files")) {
        for (const auto& [name, fileHints] : sidecar["files"].items()) {
            if (!fileHints.is_object()) {
                return fail(ErrorCode::InvalidArgument,
                            "replay: {}: files.\"{}\" must be an object", where, name);
            }
        }
    }
    return hints;
}

Result<double> ReplayHints::hint(const std::string& name, const char* key) const {
    const nlohmann::json& sidecar = sidecar_;
    const nlohmann::json* value = nullptr;
    std::string keyPath;
    if (sidecar.contains("files") && sidecar["files"].contains(name) &&
        sidecar["files"][name].contains(key)) {
        value = &sidecar["files"][name][key];
        keyPath = fmt::format("files.\"{}\".{}", name, key);
    } else if (sidecar.contains("default") && sidecar["default"].contains(key)) {
        value = &sidecar["default"][key];
        keyPath = fmt::format("default.{}", key);
    }
    if (value == nullptr) {
        return 0.0;
    }
    if (!value->is_number() || !std::isfinite(value->get<double>()) ||
        !(value->get<double>() > 0)) {
        return fail(ErrorCode::InvalidArgument, "replay: {}: {} must be a number > 0 (µm), got {}",
                    where_, keyPath, value->dump());
    }
    return value->get<double>();
}

}  // namespace microvol::drivers
