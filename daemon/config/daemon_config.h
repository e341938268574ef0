#pragma once

// microvold's configuration (config/microvold.yaml documents every key). Strict: an unknown key,
// a wrong type or a malformed file is an error naming the file and the key.

#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"

namespace microvol::daemon {

struct DaemonConfig {
    std::string dataDir;
    std::string socket;  // empty: <dataDir>/microvold.sock
    std::string logLevel = "info";
    // Bounds on work in flight (overload is answered RESOURCE_EXHAUSTED, never queued without
    // limit).
    int renderThreads = 2;       // renders at once (each is itself parallel over tiles)
    int renderBacklog = 32;      // renders, exports and slice views waiting
    int captureBacklog = 16;     // capture requests waiting for their camera
    int processingQueue = 4096;  // committed slices waiting per session
    // The render-cost limit: a render that may take more samples than this (10^9 each) is
    // refused RESOURCE_EXHAUSTED before it starts.
    int renderMaxGigasamples = kDefaultRenderGigasamples;
    // The mesh-size limit: a PLY/STL export estimated larger than this (MiB) is refused
    // RESOURCE_EXHAUSTED before it is made, unless the request allows it (allow_large).
    int meshMaxMbytes = kDefaultMeshMaxMbytes;
    // The memory budget of every session's live volume together, MiB (volume_memory.h): a volume
    // that would exceed it goes down a resolution level. 0: a quarter of the memory the process may
    // take (the machine's, or its control group's limit).
    int volumeMemoryMbytes = 0;
    // Remote access (off when tcpListen is empty): the same API on a TCP address, only with TLS
    // and bearer tokens (daemon/rpc/remote_access.h). Plaintext TCP is refused.
    std::string tcpListen;  // "HOST:PORT"
    std::string tlsCert;    // PEM certificate chain of the daemon
    std::string tlsKey;     // PEM private key
    std::string tokenFile;  // YAML list of hashed tokens with roles
    // The browser interface (off when webListen is empty): the page and the HTTP/JSON gateway
    // (daemon/web/web_gateway.h) on "HOST:PORT", with the token file's tokens. Plain HTTP only
    // on a loopback host; any other host needs tlsCert and tlsKey (then HTTPS).
    std::string webListen;
    std::string webHost;  // webListen's host, without brackets
    int webPort = 0;      // webListen's port (0: the kernel picks one)
    // The OME-Zarr stores beneath the export roots at /zarr/ without a token (read-only), for
    // viewers that cannot send one (neuroglancer); off: a viewer's token is needed.
    bool webPublicZarr = false;
    // Server-side paths clients may name (path_roots.h): where ExportZarr may write, and where
    // replay cameras may read. Absolute directories; empty: <dataDir>/exports and
    // <dataDir>/replay.
    std::vector<std::string> exportRoots;
    std::vector<std::string> replayRoots;
};

Result<DaemonConfig> loadConfig(const std::filesystem::path& file);
// The same from YAML text; `source` names it in errors.
Result<DaemonConfig> parseConfig(const std::string& yaml, const std::string& source);

}  // namespace microvol::daemon
