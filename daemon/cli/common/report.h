#pragma once

// How CLI commands end: one line on stderr for errors, an exit status for the shell.

#include <string_view>

#include "pipeline/core/error.h"

namespace microvol::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;

// Prints "microvol <command>: <message>" to stderr and returns kExitFailure.
int reportError(std::string_view command, const Error& error);

}  // namespace microvol::cli
