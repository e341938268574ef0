#pragma once

// The browser interface's files (daemon/web/static), embedded in microvold at build time
// (cmake/embed_files.cmake), so the installed daemon needs no web root on disk.

#include <string_view>

namespace microvol::daemon {

struct WebAsset {
    std::string_view path;  // "/index.html"
    std::string_view contentType;
    std::string_view bytes;
};

// The asset served at `path`, nullptr for none.
const WebAsset* findWebAsset(std::string_view path);

}  // namespace microvol::daemon
