#pragma once

// A guard for JSON that comes from outside (files, RPCs): nlohmann::json parses recursively, so a
// document of 200,000 nested '[' would overflow the stack before any schema check could refuse
// it. Check the nesting depth with a flat scan first.

#include <string_view>

#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"

namespace microvol {

// InvalidArgument naming `what` when arrays/objects nest deeper than `maxDepth` (brackets inside
// strings do not count). Says nothing else about validity: parse afterwards.
Status checkJsonNesting(std::string_view text, std::string_view what,
                        int maxDepth = kMaxJsonNesting);

}  // namespace microvol
