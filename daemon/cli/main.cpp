// microvol: the command-line client. Offline subcommands work on image files directly; the
// online ones (daemon issue) talk to microvold over its socket.

#include <vector>

#include <CLI/CLI.hpp>

#include <fmt/core.h>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/help_formatter.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/online/daemon_client.h"
#include "microvol/version.h"

int main(int argc, char** argv) {
    CLI::App app{"microvol: serial-section microscopy to 3D volumes"};
    microvol::cli::useHelpFormatter(app);  // before the subcommands, which take it over
    app.require_subcommand(1);
    app.set_version_flag("--version", fmt::format("microvol {}", microvol::kVersion));
    // Usage errors as one line, like every other error the CLI reports.
    app.failure_message([](const CLI::App* /*failed*/, const CLI::Error& e) {
        return "microvol: " + std::string(e.what()) + " (see --help)\n";
    });
    microvol::cli::addSocketOption(app);
    const std::vector<microvol::cli::Command> commands{
        microvol::cli::addSegmentCommand(app),       microvol::cli::addProcessCommand(app),
        microvol::cli::addRegisterCommand(app),      microvol::cli::addBuildCommand(app),
        microvol::cli::addRenderCommand(app),        microvol::cli::addCamerasCommand(app),
        microvol::cli::addSnapCommand(app),          microvol::cli::addInfoCommand(app),
        microvol::cli::addSessionCommand(app),       microvol::cli::addCaptureCommand(app),
        microvol::cli::addSlicesCommand(app),        microvol::cli::addZonesCommand(app),
        microvol::cli::addServeGigeCommand(app),     microvol::cli::addWatchCommand(app),
        microvol::cli::addExportCommand(app),        microvol::cli::addSliceCommand(app),
        microvol::cli::addPreviewCommand(app),       microvol::cli::addImportCommand(app),
        microvol::cli::addTokenCommand(app),         microvol::cli::addSlideCommand(app),
        microvol::cli::addBatchCommand(app),         microvol::cli::addBatchTaskCommand(app),
        microvol::cli::addCameraPreviewCommand(app),
    };
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    if (auto ok = microvol::cli::checkRemoteOptions(); !ok) {
        fmt::print(stderr, "microvol: {}\n", ok.error().message());
        return microvol::cli::kExitFailure;
    }
    for (const auto& command : commands) {
        if (command.subcommand->parsed()) {
            return command.run();
        }
    }
    return microvol::cli::kExitFailure;  // unreachable: require_subcommand(1)
}
