#include "daemon/cli/common/terminal_progress.h"

#include <unistd.h>

#include <fmt/format.h>

namespace microvol::cli {

TerminalProgress::TerminalProgress(std::string command)
    : command_(std::move(command)), terminal_(::isatty(STDERR_FILENO) != 0) {}

TerminalProgress::~TerminalProgress() {
    end();
}

void TerminalProgress::update(const std::string& stage, std::uint64_t done, std::uint64_t total) {
    if (!terminal_ || total == 0) {
        return;
    }
    const auto now = std::chrono::steady_clock::now();
    if (stage != stage_) {
        stage_ = stage;
        start_ = now;
    }
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double left =
        done > 0 ? elapsed / static_cast<double>(done) * static_cast<double>(total - done) : 0;
    // Padded: a shorter line leaves nothing of a longer one behind.
    fmt::print(stderr, "\rmicrovol {}: {} {} of {}, about {:.0f} s left{:8}", command_, stage, done,
               total, left, "");
    shown_ = true;
}

StepProgress TerminalProgress::stage(std::string name) {
    return [this, name = std::move(name)](int done, int total) {
        update(name, static_cast<std::uint64_t>(done), static_cast<std::uint64_t>(total));
    };
}

void TerminalProgress::end() {
    if (shown_) {
        fmt::print(stderr, "\n");
        shown_ = false;
    }
    stage_.clear();
}

}  // namespace microvol::cli
