#include "daemon/config/path_roots.h"

#include <algorithm>
#include <regex>

#include <fmt/format.h>

namespace microvol::daemon {

namespace fs = std::filesystem;

namespace {

// Whether `path` is `root` or beneath it, component by component (so /data2 is not under /data).
bool beneath(const fs::path& path, const fs::path& root) {
    auto p = path.begin();
    for (auto r = root.begin(); r != root.end(); ++r, ++p) {
        if (r->empty()) {
            continue;  // a trailing separator
        }
        if (p == path.end() || *p != *r) {
            return false;
        }
    }
    return true;
}

}  // namespace

PathRoots::PathRoots(std::vector<fs::path> roots) {
    for (auto& root : roots) {
        std::error_code ec;
        const fs::path resolved = fs::weakly_canonical(root, ec);
        roots_.push_back(ec ? root.lexically_normal() : resolved);
    }
}

Result<fs::path> PathRoots::resolve(const fs::path& path, std::string_view what) const {
    if (!path.is_absolute()) {
        return fail(ErrorCode::InvalidArgument,
                    "{} '{}' must be an absolute path (on the daemon's host)", what, path.string());
    }
    std::error_code ec;
    fs::path resolved = fs::weakly_canonical(path, ec);
    if (ec) {
        resolved = path.lexically_normal();
    }
    const bool allowed = std::any_of(roots_.begin(), roots_.end(),
                                     [&](const fs::path& root) { return beneath(resolved, root); });
    if (!allowed) {
        return fail(ErrorCode::PermissionDenied, "{} '{}' is not under {} ({})", what,
                    path.string(), roots_.size() == 1 ? "the allowed root" : "an allowed root",
                    roots_.empty() ? std::string("none configured") : describe());
    }
    return resolved;
}

std::string PathRoots::describe() const {
    std::string out;
    for (const auto& root : roots_) {
        out += (out.empty() ? "" : ", ") + root.string();
    }
    return out;
}

Status checkCameraUri(std::string_view uri, const PathRoots& replayRoots) {
    const auto colon = uri.find(':');
    const std::string_view scheme = uri.substr(0, colon);
    const std::string_view target =
        colon == std::string_view::npos ? std::string_view() : uri.substr(colon + 1);
    const std::string path(target.substr(0, target.find('?')));
    if (scheme == "replay") {
        auto resolved = replayRoots.resolve(path, "camera: replay path");
        if (!resolved) {
            return tl::unexpected(resolved.error());
        }
        return {};
    }
    if (scheme == "v4l2") {
        static const std::regex videoNode("/dev/video[0-9]+");
        if (!std::regex_match(path, videoNode)) {
            return fail(ErrorCode::InvalidArgument,
                        "camera: a V4L2 camera is a video node /dev/videoN, got '{}'", path);
        }
    }
    return {};
}

}  // namespace microvol::daemon
