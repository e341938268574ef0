#include "daemon/cli/online/live_export.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "daemon/cli/online/daemon_client.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::cli {

namespace {

constexpr std::string_view kName = "export";

}  // namespace

int exportThroughDaemon(const v1::ExportRequest& request, const std::string& output) {
    auto temp = pipeline::tempPathFor(output);
    if (!temp) {
        return reportError(kName, temp.error());
    }
    auto context = contextWithDeadline(std::chrono::seconds(600));
    auto reader = connect()->Export(context.get(), request);
    std::ofstream out(*temp, std::ios::binary);
    v1::ExportChunk chunk;
    std::uint64_t received = 0;
    std::uint64_t total = 0;
    std::uint64_t version = 0;
    int level = 0;
    const bool showProgress = ::isatty(STDERR_FILENO) != 0;
    // The daemon's progress while it makes a mesh, with the time left at the stage's rate so far.
    TerminalProgress making("export");
    while (reader->Read(&chunk)) {
        if (!chunk.stage().empty()) {
            making.update(chunk.stage() + " (microvold), slab", chunk.done(), chunk.total());
            continue;
        }
        making.end();
        out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
        received += chunk.data().size();
        total = chunk.total_bytes();
        version = chunk.volume_version();
        level = chunk.volume_level();
        if (showProgress) {
            fmt::print(stderr, "\rmicrovol export: {:.1f} of {:.1f} MiB",
                       double(received) / 1048576.0, double(total) / 1048576.0);
        }
    }
    making.end();
    if (showProgress && received > 0) {
        fmt::print(stderr, "\n");
    }
    out.close();
    const grpc::Status status = reader->Finish();
    std::error_code ec;
    if (!status.ok() || !out || received != total) {
        std::filesystem::remove(*temp, ec);
        if (status.ok()) {
            return reportError(
                kName, Error(ErrorCode::DataLoss,
                             fmt::format("{}: received {} of {} bytes", output, received, total)));
        }
        return reportStatus(kName, status);
    }
    if (auto ok = pipeline::commitFile(*temp, output); !ok) {
        std::filesystem::remove(*temp, ec);
        return reportError(kName, ok.error());
    }
    fmt::print("{}\n", nlohmann::json{{"output", output},
                                      {"format", request.format()},
                                      {"volume_version", version},
                                      {"volume_level", level},
                                      {"bytes", received}}
                           .dump());
    return kExitOk;
}

int exportZarrThroughDaemon(const v1::ExportZarrRequest& request, const std::string& output) {
    // Live exports have no deadline: they end with --until-slices or when the user stops them.
    auto context = contextWithDeadline(std::chrono::seconds(request.live() ? 0 : 600));
    auto reader = connect()->ExportZarr(context.get(), request);
    v1::ExportZarrProgress progress;
    v1::ExportZarrProgress last;
    const bool showProgress = ::isatty(STDERR_FILENO) != 0;
    while (reader->Read(&progress)) {
        last = progress;
        if (showProgress) {
            fmt::print(stderr, "\rmicrovol export: {} slices in {} (volume version {})",
                       progress.slices(), output, progress.volume_version());
        } else if (request.live()) {
            fmt::print("{}\n", nlohmann::json{{"slices", progress.slices()},
                                              {"volume_version", progress.volume_version()},
                                              {"rewritten", progress.rewritten()},
                                              {"append_ms", progress.append_ms()},
                                              {"volume_level", progress.volume_level()}}
                                   .dump());
            std::fflush(stdout);
        }
    }
    if (showProgress) {
        fmt::print(stderr, "\n");
    }
    const grpc::Status status = reader->Finish();
    if (!status.ok()) {
        return reportStatus(kName, status);
    }
    fmt::print("{}\n", nlohmann::json{{"output", output},
                                      {"format", "ome-zarr"},
                                      {"slices", last.slices()},
                                      {"volume_version", last.volume_version()},
                                      {"volume_level", last.volume_level()}}
                           .dump());
    return kExitOk;
}

}  // namespace microvol::cli
