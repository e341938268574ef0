#include "daemon/config/daemon_config.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace microvol::daemon {

namespace {

constexpr const char* kKnownKeys =
    "data_dir, socket, log_level, render_threads, render_backlog, capture_backlog, "
    "processing_queue, render_max_gigasamples, mesh_max_mbytes, volume_memory_mbytes, tcp_listen, "
    "tls_cert, tls_key, token_file, "
    "web_listen, web_public_zarr, export_roots, replay_roots";

struct IntegerKey {
    const char* key;
    int DaemonConfig::*field;
    int minimum;
    int maximum;
};
constexpr IntegerKey kIntegerKeys[] = {
    {"render_threads", &DaemonConfig::renderThreads, 1, 64},
    {"render_backlog", &DaemonConfig::renderBacklog, 1, 10000},
    {"capture_backlog", &DaemonConfig::captureBacklog, 1, 10000},
    {"processing_queue", &DaemonConfig::processingQueue, 1, 1000000},
    {"render_max_gigasamples", &DaemonConfig::renderMaxGigasamples, 1, 1000000},
    {"mesh_max_mbytes", &DaemonConfig::meshMaxMbytes, 1, 1000000},
    {"volume_memory_mbytes", &DaemonConfig::volumeMemoryMbytes, 0, 100000000},
};

Result<int> integerValue(const YAML::Node& node, const IntegerKey& key, const std::string& source) {
    int value = 0;
    if (!node.IsScalar() || !YAML::convert<int>::decode(node, value)) {
        return fail(ErrorCode::InvalidArgument, "{}: '{}' must be an integer", source, key.key);
    }
    if (value < key.minimum || value > key.maximum) {
        return fail(ErrorCode::InvalidArgument, "{}: '{}' must be within {}..{}, got {}", source,
                    key.key, key.minimum, key.maximum, value);
    }
    return value;
}

Result<std::string> stringValue(const YAML::Node& node, const std::string& key,
                                const std::string& source) {
    if (!node.IsScalar()) {
        return fail(ErrorCode::InvalidArgument, "{}: '{}' must be a string", source, key);
    }
    return node.as<std::string>();
}

// A list of absolute directories.
Result<std::vector<std::string>> rootsValue(const YAML::Node& node, const std::string& key,
                                            const std::string& source) {
    if (!node.IsSequence()) {
        return fail(ErrorCode::InvalidArgument, "{}: '{}' must be a list of directories", source,
                    key);
    }
    std::vector<std::string> roots;
    for (const auto& item : node) {
        if (!item.IsScalar() || item.as<std::string>().empty() ||
            item.as<std::string>().front() != '/') {
            return fail(ErrorCode::InvalidArgument,
                        "{}: '{}' entries must be absolute directories, got '{}'", source, key,
                        item.IsScalar() ? item.as<std::string>() : "a non-string");
        }
        roots.push_back(item.as<std::string>());
    }
    return roots;
}

bool isLoopback(const std::string& host) {
    return host == "localhost" || host == "::1" || host.starts_with("127.");
}

// web_listen's HOST:PORT into the config, with its rules.
Status parseWebListen(DaemonConfig& config, const std::string& source) {
    const std::string& listen = config.webListen;
    const auto colon = listen.rfind(':');
    if (colon == std::string::npos || colon == 0) {
        return fail(ErrorCode::InvalidArgument, "{}: web_listen must be HOST:PORT, got '{}'",
                    source, listen);
    }
    std::string host = listen.substr(0, colon);
    if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
        host = host.substr(1, host.size() - 2);
    }
    const std::string port = listen.substr(colon + 1);
    if (port.empty() || port.size() > 5 ||
        port.find_first_not_of("0123456789") != std::string::npos || std::stoi(port) > 65535) {
        return fail(ErrorCode::InvalidArgument, "{}: web_listen's port must be 0..65535, got '{}'",
                    source, port);
    }
    if (!isLoopback(host) && (config.tlsCert.empty() || config.tlsKey.empty())) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: web_listen on {} needs tls_cert and tls_key: plain HTTP is served only "
                    "on a loopback address (127.0.0.1, ::1, localhost)",
                    source, host);
    }
    if (config.tokenFile.empty()) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: web_listen needs token_file: every browser logs in with a token", source);
    }
    config.webHost = host;
    config.webPort = std::stoi(port);
    return {};
}

}  // namespace

Result<DaemonConfig> parseConfig(const std::string& yaml, const std::string& source) {
    YAML::Node root;
    try {
        root = YAML::Load(yaml);
    } catch (const YAML::Exception& e) {
        return fail(ErrorCode::InvalidArgument, "{}: malformed YAML: {}", source, e.what());
    }
    DaemonConfig config;
    if (root.IsNull()) {
        return config;  // an empty file: all defaults
    }
    if (!root.IsMap()) {
        return fail(ErrorCode::InvalidArgument, "{}: expected a mapping of keys to values", source);
    }
    for (const auto& entry : root) {
        if (!entry.first.IsScalar()) {  // YAML allows a mapping or a list as a key
            return fail(ErrorCode::InvalidArgument, "{}: every key must be a plain name", source);
        }
        const std::string key = entry.first.as<std::string>();
        const auto integer = std::find_if(std::begin(kIntegerKeys), std::end(kIntegerKeys),
                                          [&](const IntegerKey& k) { return key == k.key; });
        if (integer != std::end(kIntegerKeys)) {
            auto value = integerValue(entry.second, *integer, source);
            if (!value) {
                return tl::unexpected(value.error());
            }
            config.*(integer->field) = *value;
            continue;
        }
        if (key == "web_public_zarr") {
            if (!entry.second.IsScalar() ||
                !YAML::convert<bool>::decode(entry.second, config.webPublicZarr)) {
                return fail(ErrorCode::InvalidArgument,
                            "{}: 'web_public_zarr' must be true or false", source);
            }
            continue;
        }
        if (key == "export_roots" || key == "replay_roots") {
            auto roots = rootsValue(entry.second, key, source);
            if (!roots) {
                return tl::unexpected(roots.error());
            }
            (key == "export_roots" ? config.exportRoots : config.replayRoots) = *roots;
            continue;
        }
        std::string* target = nullptr;
        if (key == "data_dir") {
            target = &config.dataDir;
        } else if (key == "socket") {
            target = &config.socket;
        } else if (key == "log_level") {
            target = &config.logLevel;
        } else if (key == "tcp_listen") {
            target = &config.tcpListen;
        } else if (key == "tls_cert") {
            target = &config.tlsCert;
        } else if (key == "tls_key") {
            target = &config.tlsKey;
        } else if (key == "token_file") {
            target = &config.tokenFile;
        } else if (key == "web_listen") {
            target = &config.webListen;
        } else {
            return fail(ErrorCode::InvalidArgument, "{}: unknown key '{}' (known: {})", source, key,
                        kKnownKeys);
        }
        auto value = stringValue(entry.second, key, source);
        if (!value) {
            return tl::unexpected(value.error());
        }
        *target = *value;
    }
    if (!config.tcpListen.empty()) {
        if (config.tlsCert.empty() || config.tlsKey.empty()) {
            return fail(ErrorCode::InvalidArgument,
                        "{}: tcp_listen needs tls_cert and tls_key: microvold refuses plaintext "
                        "TCP (reach the Unix socket over SSH instead)",
                        source);
        }
        if (config.tokenFile.empty()) {
            return fail(ErrorCode::InvalidArgument,
                        "{}: tcp_listen needs token_file: remote clients must present a token",
                        source);
        }
    }
    if (!config.webListen.empty()) {
        if (auto ok = parseWebListen(config, source); !ok) {
            return tl::unexpected(ok.error());
        }
    }
    return config;
}

Result<DaemonConfig> loadConfig(const std::filesystem::path& file) {
    std::ifstream in(file);
    if (!in) {
        return fail(ErrorCode::NotFound, "{}: cannot open the configuration", file.string());
    }
    std::ostringstream text;
    text << in.rdbuf();
    return parseConfig(text.str(), file.string());
}

}  // namespace microvol::daemon
