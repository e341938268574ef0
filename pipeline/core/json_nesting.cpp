#include "pipeline/core/json_nesting.h"

namespace microvol {

Status checkJsonNesting(std::string_view text, std::string_view what, int maxDepth) {
    int depth = 0;
    bool inString = false;
    bool escaped = false;
    for (const char c : text) {
        if (inString) {
            if (escaped) {
                escaped = false;
            } else if (c == '\\') {
                escaped = true;
            } else if (c == '"') {
                inString = false;
            }
            continue;
        }
        if (c == '"') {
            inString = true;
        } else if (c == '[' || c == '{') {
            if (++depth > maxDepth) {
                return fail(ErrorCode::InvalidArgument, "{}: JSON nests deeper than {} levels",
                            what, maxDepth);
            }
        } else if (c == ']' || c == '}') {
            --depth;
        }
    }
    return {};
}

}  // namespace microvol
