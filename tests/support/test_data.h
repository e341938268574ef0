#pragma once

// Locations of the data bundled in tests/data (set at configure time; never ../shared).

#include <filesystem>

namespace microvol::testing {

inline std::filesystem::path testDataDir() {
    return MICROVOL_TEST_DATA_DIR;
}
inline std::filesystem::path ihcImagePath() {
    return testDataDir() / "ihc-colon" / "ihc.png";
}
inline std::filesystem::path sampleSeriesDir() {
    return testDataDir() / "deepslice-glta" / "sections-50pc";
}

}  // namespace microvol::testing
