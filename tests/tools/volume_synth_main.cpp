// microvol-synth-volume: writes a synthetic section stack as an OME-TIFF volume (benchmarks,
// renderer demos, the VTK peer).

#include <string>

#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include "pipeline/export/ome_tiff.h"
#include "tests/tools/synthetic_volume.h"

int main(int argc, char** argv) {
    CLI::App app{"microvol-synth-volume: synthetic OME-TIFF volume"};
    microvol::testing::SyntheticVolumeOptions o;
    std::string output;
    app.add_option("-o,--output", output, "OME-TIFF file")->required();
    app.add_option("--width", o.width)->check(CLI::Range(8, 8192))->capture_default_str();
    app.add_option("--height", o.height)->check(CLI::Range(8, 8192))->capture_default_str();
    app.add_option("--depth", o.depth)->check(CLI::Range(1, 4096))->capture_default_str();
    app.add_option("--pixel-size", o.pixelSizeUm)->capture_default_str();
    app.add_option("--thickness", o.thicknessUm)->capture_default_str();
    app.add_option("--nuclei", o.nuclei)->capture_default_str();
    app.add_option("--seed", o.seed)->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    if (auto ok =
            microvol::pipeline::writeOmeTiff(output, microvol::testing::makeSyntheticVolume(o));
        !ok) {
        fmt::print(stderr, "microvol-synth-volume: {}\n", ok.error().message());
        return 1;
    }
    return 0;
}
