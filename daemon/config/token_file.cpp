#include "daemon/config/token_file.h"

#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

namespace microvol::daemon {

std::string_view roleName(Role role) {
    return role == Role::Operator ? "operator" : "viewer";
}

Result<std::vector<TokenEntry>> parseTokenFile(const std::string& text, const std::string& source) {
    YAML::Node root;
    try {
        root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
        return fail(ErrorCode::InvalidArgument, "{}: malformed YAML: {}", source, e.what());
    }
    if (!root.IsMap() || !root["tokens"] || !root["tokens"].IsSequence()) {
        return fail(ErrorCode::InvalidArgument, "{}: expected 'tokens:' with a list of entries",
                    source);
    }
    std::vector<TokenEntry> tokens;
    std::size_t index = 0;
    for (const auto& node : root["tokens"]) {
        const auto where = fmt::format("{}: token {}", source, index++);
        if (!node.IsMap() || !node["name"] || !node["role"] || !node["sha256"]) {
            return fail(ErrorCode::InvalidArgument, "{}: needs name, role and sha256", where);
        }
        for (const char* key : {"name", "role", "sha256"}) {
            if (!node[key].IsScalar()) {
                return fail(ErrorCode::InvalidArgument, "{}: {} must be a plain string", where,
                            key);
            }
        }
        TokenEntry entry;
        entry.name = node["name"].as<std::string>();
        const auto role = node["role"].as<std::string>();
        if (role != "viewer" && role != "operator") {
            return fail(ErrorCode::InvalidArgument,
                        "{} ('{}'): role must be viewer or operator, got '{}'", where, entry.name,
                        role);
        }
        entry.role = role == "operator" ? Role::Operator : Role::Viewer;
        entry.sha256 = node["sha256"].as<std::string>();
        const bool hex = entry.sha256.size() == 64 &&
                         entry.sha256.find_first_not_of("0123456789abcdef") == std::string::npos;
        if (!hex) {
            return fail(ErrorCode::InvalidArgument,
                        "{} ('{}'): sha256 must be 64 lower-case hex digits (the hash, never the "
                        "token itself)",
                        where, entry.name);
        }
        tokens.push_back(std::move(entry));
    }
    if (tokens.empty()) {
        return fail(ErrorCode::InvalidArgument, "{}: holds no tokens", source);
    }
    return tokens;
}

Result<std::vector<TokenEntry>> loadTokenFile(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    if (!in) {
        return fail(ErrorCode::NotFound, "{}: cannot read the token file", file.string());
    }
    std::ostringstream text;
    text << in.rdbuf();
    return parseTokenFile(text.str(), file.string());
}

}  // namespace microvol::daemon
