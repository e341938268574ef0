// microvol-synth: writes synthetic sections and their ground-truth nuclei masks as PNG files
// (section_NNN.png, nuclei_NNN.png) for demos, manual tuning and peer benchmarks.

#include <filesystem>
#include <string>

#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include "pipeline/io/image_file.h"
#include "tests/tools/synthetic_section.h"

int main(int argc, char** argv) {
    CLI::App app{"microvol-synth: synthetic sections with known nuclei masks"};
    std::string outDir;
    int count = 1;
    std::string format = "Mono8";
    microvol::testing::SyntheticOptions options;
    app.add_option("-o,--output-dir", outDir, "Directory for the PNG files")->required();
    app.add_option("--count", count, "Number of sections")->check(CLI::Range(1, 10000));
    app.add_option("--format", format, "Mono8, Mono16 or RGB8")->capture_default_str();
    app.add_option("--width", options.width)->check(CLI::Range(16, 16384))->capture_default_str();
    app.add_option("--height", options.height)->check(CLI::Range(16, 16384))->capture_default_str();
    app.add_option("--seed", options.seed)->capture_default_str();
    app.add_option("--nuclei", options.nucleusCount)
        ->check(CLI::Range(0, 100000))
        ->capture_default_str();
    CLI11_PARSE(app, argc, argv);

    auto parsed = microvol::parsePixelFormat(format);
    if (!parsed) {
        fmt::print(stderr, "microvol-synth: {}\n", parsed.error().message());
        return 1;
    }
    options.format = *parsed;
    std::filesystem::create_directories(outDir);
    const std::uint64_t firstSeed = options.seed;
    for (int i = 0; i < count; ++i) {
        options.seed = firstSeed + static_cast<std::uint64_t>(i);
        const auto section = microvol::testing::makeSyntheticSection(options);
        const auto dir = std::filesystem::path(outDir);
        for (const auto& [name, image] :
             {std::pair{fmt::format("section_{:03}.png", i), section.image},
              std::pair{fmt::format("nuclei_{:03}.png", i), section.nucleiMask}}) {
            if (auto ok = microvol::pipeline::writeImage(dir / name, image); !ok) {
                fmt::print(stderr, "microvol-synth: {}\n", ok.error().message());
                return 1;
            }
        }
    }
    fmt::print("threshold {}\n", microvol::testing::separatingThreshold(options));
    return 0;
}
