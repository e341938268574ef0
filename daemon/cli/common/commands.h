#pragma once

// Subcommands of the `microvol` CLI. Each add…Command registers a subcommand and its options on
// the app and returns how to run it once parsing chose it. Contract for every command: exit
// status 0 on success; on failure one line "microvol <command>: <message>" on stderr and a
// non-zero status.

#include <filesystem>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

namespace microvol::cli {

// For every option naming a file a command writes: the file's folder must exist. Checked when the
// command line is parsed, so a mistyped folder is reported before any work, not after it
// ("--output: folder out/vols does not exist").
inline const CLI::Validator& outputPath() {
    static const CLI::Validator check(
        [](std::string& path) -> std::string {
            const std::filesystem::path folder = std::filesystem::path(path).parent_path();
            if (!folder.empty() && !std::filesystem::is_directory(folder)) {
                return "folder " + folder.string() + " does not exist";
            }
            return {};
        },
        "PATH");
    return check;
}

// --socket PATH: where the online commands find microvold.
void addSocketOption(CLI::App& app);

struct Command {
    CLI::App* subcommand;
    std::function<int()> run;  // owns the parsed option values
};

Command addBatchCommand(CLI::App& app);
Command addBatchTaskCommand(CLI::App& app);
Command addBuildCommand(CLI::App& app);
Command addCameraPreviewCommand(CLI::App& app);
Command addCamerasCommand(CLI::App& app);
Command addCaptureCommand(CLI::App& app);
Command addExportCommand(CLI::App& app);
Command addImportCommand(CLI::App& app);
Command addInfoCommand(CLI::App& app);
Command addPreviewCommand(CLI::App& app);
Command addProcessCommand(CLI::App& app);
Command addRenderCommand(CLI::App& app);
Command addRegisterCommand(CLI::App& app);
Command addSegmentCommand(CLI::App& app);
Command addServeGigeCommand(CLI::App& app);
Command addSessionCommand(CLI::App& app);
Command addSliceCommand(CLI::App& app);
Command addSlideCommand(CLI::App& app);
Command addSlicesCommand(CLI::App& app);
Command addSnapCommand(CLI::App& app);
Command addTokenCommand(CLI::App& app);
Command addWatchCommand(CLI::App& app);
Command addZonesCommand(CLI::App& app);

}  // namespace microvol::cli
