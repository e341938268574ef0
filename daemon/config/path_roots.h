#pragma once

// What a client may name on the daemon's host: server-side paths (ExportZarr's store, a replay
// camera's files) only beneath configured root directories, camera devices only by their
// documented names. A refusal names the rule and the roots, never whether the path exists, so
// the daemon is no oracle for other files.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/core/error.h"

namespace microvol::daemon {

class PathRoots {
  public:
    // `roots`: absolute directories (each resolved once, symlinks included; missing ones are
    // kept as given).
    explicit PathRoots(std::vector<std::filesystem::path> roots);

    // `path` resolved (`..` and the symlinks of its existing part followed) when the result lies
    // beneath a root (or is one). Errors: InvalidArgument (not absolute), PermissionDenied
    // ("<what> '<path>' is not under <the roots>").
    Result<std::filesystem::path> resolve(const std::filesystem::path& path,
                                          std::string_view what) const;

    const std::vector<std::filesystem::path>& roots() const { return roots_; }
    // The roots as one line for messages and --check-config: "/a, /b".
    std::string describe() const;

  private:
    std::vector<std::filesystem::path> roots_;
};

// A session's camera URI, as the daemon accepts it: replay:<files> beneath a replay root;
// v4l2:/dev/videoN; other schemes (GigE Vision, libcamera) name cameras, not files, and pass.
// Errors as PathRoots::resolve, InvalidArgument for a V4L2 path that is not a video node.
Status checkCameraUri(std::string_view uri, const PathRoots& replayRoots);

}  // namespace microvol::daemon
