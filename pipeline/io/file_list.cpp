#include "pipeline/io/file_list.h"

#include <algorithm>
#include <array>
#include <cctype>

namespace microvol::pipeline {

namespace {

bool isDigit(char c) {
    return std::isdigit(static_cast<unsigned char>(c)) != 0;
}

}  // namespace

bool naturalLess(std::string_view a, std::string_view b) {
    std::size_t i = 0;
    std::size_t j = 0;
    while (i < a.size() && j < b.size()) {
        if (isDigit(a[i]) && isDigit(b[j])) {
            // Compare digit runs by value: skip leading zeros, then longer run = larger.
            std::size_t ei = i;
            std::size_t ej = j;
            while (ei < a.size() && isDigit(a[ei])) {
                ++ei;
            }
            while (ej < b.size() && isDigit(b[ej])) {
                ++ej;
            }
            std::string_view da = a.substr(i, ei - i);
            std::string_view db = b.substr(j, ej - j);
            da.remove_prefix(std::min(da.find_first_not_of('0'), da.size()));
            db.remove_prefix(std::min(db.find_first_not_of('0'), db.size()));
            if (da.size() != db.size()) {
                return da.size() < db.size();
            }
            if (da != db) {
                return da < db;
            }
            i = ei;
            j = ej;
            continue;
        }
        if (a[i] != b[j]) {
            return a[i] < b[j];
        }
        ++i;
        ++j;
    }
    return a.size() - i < b.size() - j;
}

bool isSliceImageFile(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    // Flat images, then the single-file whole-slide formats (a pyramidal TIFF is a .tif).
    static constexpr std::array<std::string_view, 12> kExtensions{
        ".png",  ".tif", ".tiff", ".jpg",  ".jpeg", ".svs",
        ".ndpi", ".scn", ".bif",  ".mrxs", ".vms",  ".vmu"};
    return std::find(kExtensions.begin(), kExtensions.end(), ext) != kExtensions.end();
}

Result<std::vector<std::filesystem::path>> expandSliceInputs(
    const std::vector<std::filesystem::path>& inputs) {
    std::vector<std::filesystem::path> files;
    for (const auto& input : inputs) {
        std::error_code ec;
        if (std::filesystem::is_directory(input, ec)) {
            std::vector<std::filesystem::path> found;
            for (const auto& entry : std::filesystem::directory_iterator(input, ec)) {
                if (entry.is_regular_file() && isSliceImageFile(entry.path())) {
                    found.push_back(entry.path());
                }
            }
            if (ec) {
                return fail(ErrorCode::Io, "{}: cannot list directory: {}", input.string(),
                            ec.message());
            }
            std::sort(found.begin(), found.end(), [](const auto& x, const auto& y) {
                return naturalLess(x.filename().string(), y.filename().string());
            });
            files.insert(files.end(), found.begin(), found.end());
        } else if (std::filesystem::exists(input, ec)) {
            files.push_back(input);
        } else {
            return fail(ErrorCode::NotFound, "{}: no such file or directory", input.string());
        }
    }
    if (files.empty()) {
        return fail(ErrorCode::InvalidArgument,
                    "no slice images (.png .tif .tiff .jpg .jpeg) found");
    }
    return files;
}

}  // namespace microvol::pipeline
