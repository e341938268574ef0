#include "daemon/cli/common/report.h"

#include <fmt/core.h>

namespace microvol::cli {

int reportError(std::string_view command, const Error& error) {
    fmt::print(stderr, "microvol {}: {}\n", command, error.message());
    return kExitFailure;
}

}  // namespace microvol::cli
