#pragma once

// Comparing two directory trees file by file, byte for byte (an OME-Zarr store against another).

#include <filesystem>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/scratch.h"

namespace microvol::testing {

inline std::set<std::string> relativeFiles(const std::filesystem::path& root) {
    std::set<std::string> files;
    std::error_code ec;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(root, ec)) {
        if (entry.is_regular_file()) {
            files.insert(entry.path().lexically_relative(root).string());
        }
    }
    return files;
}

// Success when both trees hold the same files with the same bytes; else the first difference.
inline ::testing::AssertionResult sameTree(const std::filesystem::path& a,
                                           const std::filesystem::path& b) {
    const auto filesA = relativeFiles(a);
    const auto filesB = relativeFiles(b);
    if (filesA.empty()) {
        return ::testing::AssertionFailure() << a << " holds no files";
    }
    if (filesA != filesB) {
        return ::testing::AssertionFailure()
               << a << " holds " << filesA.size() << " files, " << b << " " << filesB.size();
    }
    for (const auto& file : filesA) {
        if (fileBytes(a / file) != fileBytes(b / file)) {
            return ::testing::AssertionFailure() << file << " differs";
        }
    }
    return ::testing::AssertionSuccess() << filesA.size() << " files alike";
}

}  // namespace microvol::testing
