// microvol slide FILE: what a whole-slide image holds — its format, pyramid levels, the
// scanner's pixel size and objective — and the finest pixel size at which microvol can read it
// as one section, to choose --pixel-size (or a session's pixel size) from.

#include <memory>
#include <string>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "pipeline/io/whole_slide.h"

namespace microvol::cli {

namespace {

nlohmann::json slideJson(const pipeline::SlideInfo& info) {
    nlohmann::json levels = nlohmann::json::array();
    for (const auto& level : info.levels) {
        nlohmann::json entry{
            {"width", level.width}, {"height", level.height}, {"downsample", level.downsample}};
        if (info.hasPixelSize()) {
            entry["pixel_size_um"] = {info.pixelWidthUm * level.downsample,
                                      info.pixelHeightUm * level.downsample};
        }
        levels.push_back(entry);
    }
    nlohmann::json out{{"vendor", info.vendor}, {"levels", levels}};
    // Unknown values are null, not 0: a scan has no pixel size of 0.
    out["pixel_size_um"] = info.hasPixelSize()
                               ? nlohmann::json{info.pixelWidthUm, info.pixelHeightUm}
                               : nlohmann::json(nullptr);
    out["objective"] = info.objective > 0 ? nlohmann::json(info.objective) : nullptr;
    out["finest_pixel_size_um"] = info.hasPixelSize()
                                      ? nlohmann::json(pipeline::finestFittingPixelUm(info))
                                      : nlohmann::json(nullptr);
    return out;
}

}  // namespace

Command addSlideCommand(CLI::App& app) {
    auto file = std::make_shared<std::string>();
    CLI::App* sub = app.add_subcommand(
        "slide", "Describe a whole-slide image: format, levels, pixel size, objective");
    sub->add_option("FILE", *file, "SVS, NDPI, MRXS, SCN, BIF or pyramidal TIFF")->required();
    return Command{sub, [file] {
                       auto info = pipeline::inspectSlide(*file);
                       if (!info) {
                           return reportError("slide", info.error());
                       }
                       fmt::print("{}\n", slideJson(*info).dump());
                       return kExitOk;
                   }};
}

}  // namespace microvol::cli
