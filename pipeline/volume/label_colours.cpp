#include "pipeline/volume/label_colours.h"

namespace microvol::pipeline {

namespace {

// Distinct hues first (zones are few: the paper's tables have four), then a gray.
constexpr std::array<std::array<std::uint8_t, 3>, 8> kZonePalette{{
    {64, 140, 242},
    {77, 204, 89},
    {204, 102, 217},
    {242, 140, 38},
    {77, 217, 217},
    {242, 217, 51},
    {230, 51, 51},
    {153, 153, 153},
}};

constexpr std::array<std::uint8_t, 3> kNucleusRed{230, 51, 51};

}  // namespace

std::array<std::uint8_t, 3> labelColour(LabelChannel channel, int label) {
    if (channel == LabelChannel::Nuclei) {
        return kNucleusRed;
    }
    return kZonePalette[static_cast<std::size_t>(label - 1) % kZonePalette.size()];
}

}  // namespace microvol::pipeline
