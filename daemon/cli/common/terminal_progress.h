#pragma once

// A progress line for long commands, on standard error while it is a terminal (nothing
// otherwise, so scripts and pipes see only the result): "microvol COMMAND: STAGE N of M, about
// S s left", the time left from the stage's rate so far. One line, rewritten in place; a new
// stage starts the rate again.

#include <chrono>
#include <cstdint>
#include <string>

#include "pipeline/core/progress.h"

namespace microvol::cli {

class TerminalProgress {
  public:
    explicit TerminalProgress(std::string command);
    ~TerminalProgress();  // ends the line, if one was shown
    TerminalProgress(const TerminalProgress&) = delete;
    TerminalProgress& operator=(const TerminalProgress&) = delete;

    // `done` units of `total` of `stage` (e.g. "registration, slice", "mesh, slab").
    void update(const std::string& stage, std::uint64_t done, std::uint64_t total);
    // update() for one stage, as the pipeline's callbacks take it.
    StepProgress stage(std::string name);
    // Ends the line now (before other output).
    void end();

  private:
    const std::string command_;
    const bool terminal_;
    bool shown_ = false;
    std::string stage_;
    std::chrono::steady_clock::time_point start_;
};

}  // namespace microvol::cli
