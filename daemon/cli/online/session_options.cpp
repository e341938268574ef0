#include "daemon/cli/online/session_options.h"

#include <charconv>

#include "daemon/api/parameter_table.h"
#include "daemon/api/session_messages.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/parameters/processing_json.h"

namespace microvol::cli {

namespace {

// "otsu": unset (Otsu's suggestion on the series' first slice, then recorded); else a gray level.
Result<std::optional<int>> parseThreshold(const std::string& text) {
    if (text == "otsu") {
        return std::optional<int>{};
    }
    int level = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), level);
    if (error != std::errc{} || end != text.data() + text.size()) {
        return fail(ErrorCode::InvalidArgument,
                    "--threshold must be a gray level or otsu, got '{}'", text);
    }
    return std::optional<int>{level};
}

}  // namespace

void addProcessingOptions(CLI::App& command, ProcessingOptions& o) {
    addParameterOptions(command, daemon::processingFields(), o.processing, o.texts);
    command.add_flag("--segment,!--no-segment", o.segment,
                     "segment nuclei and merge them into the slices (or stop)");
    command.add_option("--threshold", o.threshold,
                       "segmentation gray level, or otsu (default: Otsu on the first slice, "
                       "recorded)");
    addParameterOptions(command, daemon::segmentationFields(), o.segmentation, o.segmentationTexts);
    command.add_flag("--zones,!--no-zones", o.zones,
                     "map tissue zones live: stored outlines, carried to the next slices");
    command.add_option("--zone-table", o.zoneTable,
                       "the session's zone table (JSON file; default: each outline's own, else "
                       "the paper's Table 1)");
}

Result<bool> writeGivenProcessing(ProcessingOptions& o, const CLI::App& command,
                                  v1::ProcessingParameters& message) {
    if (auto ok = o.readTexts(); !ok) {
        return tl::unexpected(ok.error());
    }
    const auto processing = givenFields(daemon::processingFields(), command);
    api::toApi(processing, o.processing, &message);

    const bool segmentGiven = optionGiven(command, "--segment");
    const bool thresholdGiven = optionGiven(command, "--threshold");
    const auto segmentation = givenFields(daemon::segmentationFields(), command);
    if (segmentGiven && !o.segment) {
        if (thresholdGiven || !segmentation.empty()) {
            return fail(ErrorCode::InvalidArgument,
                        "--no-segment stops segmenting: it takes no segmentation options");
        }
        message.clear_segmentation();
    } else if (segmentGiven) {
        message.mutable_segmentation();
    }
    if (thresholdGiven || !segmentation.empty()) {
        if (!message.has_segmentation()) {
            const std::string option =
                thresholdGiven ? "threshold" : std::string(segmentation.front()->option);
            return fail(ErrorCode::InvalidArgument, "--{} is a segmentation option: add --segment",
                        option);
        }
        api::toApi(segmentation, o.segmentation, message.mutable_segmentation());
        if (thresholdGiven) {
            auto threshold = parseThreshold(o.threshold);
            if (!threshold) {
                return tl::unexpected(threshold.error());
            }
            if (*threshold) {
                message.mutable_segmentation()->set_threshold(**threshold);
            } else {
                message.mutable_segmentation()->clear_threshold();
            }
        }
    }

    const bool zonesGiven = optionGiven(command, "--zones");
    const bool tableGiven = optionGiven(command, "--zone-table");
    if (zonesGiven && !o.zones) {
        if (tableGiven) {
            return fail(ErrorCode::InvalidArgument,
                        "--no-zones stops mapping zones: it takes no --zone-table");
        }
        message.clear_zones();
    } else if (zonesGiven) {
        message.mutable_zones();
    }
    if (tableGiven) {  // a table turns zones on
        auto table = readInputFile(o.zoneTable);
        if (!table) {
            return tl::unexpected(table.error());
        }
        message.mutable_zones()->set_table_json(*table);
    }
    return !processing.empty() || segmentGiven || thresholdGiven || !segmentation.empty() ||
           zonesGiven || tableGiven;
}

void addCameraOptions(CLI::App& command, CameraOptions& o) {
    addParameterOptions(command, daemon::cameraSettingsFields(), o.settings, o.texts);
}

Result<bool> writeGivenCamera(CameraOptions& o, const CLI::App& command,
                              v1::CameraSettings& message) {
    if (auto ok = readParameterTexts(daemon::cameraSettingsFields(), o.texts, o.settings); !ok) {
        return tl::unexpected(ok.error());
    }
    const auto camera = givenFields(daemon::cameraSettingsFields(), command);
    api::toApi(camera, o.settings, &message);
    return !camera.empty();
}

nlohmann::json cameraSettingsJson(const v1::CameraSettings& message) {
    auto settings = daemon::cameraSettingsFrom(message);
    if (!settings) {
        return settings.error().message();  // the daemon sent what it cannot read
    }
    return nlohmann::json::parse(daemon::cameraSettingsJson(*settings));
}

nlohmann::json processingJson(const v1::ProcessingParameters& message) {
    auto parameters = daemon::processingFrom(message);
    if (!parameters) {
        return parameters.error().message();  // the daemon sent what it cannot read
    }
    return nlohmann::json::parse(daemon::processingJson(*parameters));
}

}  // namespace microvol::cli
