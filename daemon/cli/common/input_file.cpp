#include "daemon/cli/common/input_file.h"

#include <filesystem>
#include <fstream>
#include <sstream>

namespace microvol::cli {

Result<std::string> readInputFile(const std::string& path, std::size_t maxBytes) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    if (!ec && size > maxBytes) {
        return fail(ErrorCode::ResourceExhausted, "{}: {} bytes, more than the {} this input takes",
                    path, size, maxBytes);
    }
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        return fail(ErrorCode::NotFound, "{}: cannot open", path);
    }
    std::ostringstream bytes;
    bytes << in.rdbuf();
    if (bytes.str().size() > maxBytes) {
        return fail(ErrorCode::ResourceExhausted, "{}: more than the {} bytes this input takes",
                    path, maxBytes);
    }
    return bytes.str();
}

}  // namespace microvol::cli
