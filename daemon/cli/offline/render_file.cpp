#include "daemon/cli/offline/render_file.h"

#include <algorithm>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/report.h"
#include "pipeline/io/image_file.h"
#include "pipeline/render/classifier_json.h"
#include "pipeline/render/fitted_classifier.h"

namespace microvol::cli {

int renderVolumeFile(FileRender o) {
    constexpr std::string_view kName = "render";
    if (o.repeat < 1 || o.repeat > 10000) {
        return reportError(kName,
                           Error(ErrorCode::InvalidArgument,
                                 fmt::format("repeat must be within 1..10000, got {}", o.repeat)));
    }
    if (!o.classifierJson.empty()) {
        auto fromFile = pipeline::classifierFromJson(o.classifierJson);
        if (!fromFile) {
            return reportError(kName, fromFile.error().withContext(o.classifierFile));
        }
        o.params.classifier = *fromFile;
    }
    auto input = readVolumeInput(o.input);
    if (!input) {
        return reportError(kName, input.error());
    }
    const pipeline::Volume& volume = input->volume;
    // The same rule as the Render RPC (render_parameters.h): fitted when nothing set it.
    bool fitted = false;
    if (o.classifierJson.empty() && o.fitClassifier) {
        if (auto levels = pipeline::tissueLevels(pipeline::grayHistogram(volume))) {
            o.params.classifier = pipeline::fittedClassifier(o.params.classifier.kind, *levels);
            fitted = true;
        }
    }
    const pipeline::VolumeRenderer renderer(volume);
    std::vector<double> times;
    std::uint64_t samples = 0;
    cv::Mat image;
    for (int i = 0; i < o.repeat; ++i) {
        pipeline::RenderStats stats;
        auto rendered = renderer.render(o.params, &stats, {}, o.schedule);
        if (!rendered) {
            return reportError(kName, rendered.error());
        }
        if (i == 0) {
            image = *rendered;
        }
        times.push_back(stats.milliseconds);
        samples = stats.samples;
        o.params.camera.azimuthDeg += 1.0;  // repeat orbits one degree per frame
    }
    if (auto ok = pipeline::writeImage(o.output, image); !ok) {
        return reportError(kName, ok.error());
    }
    nlohmann::json report{
        {"image", o.output},
        {"width", o.params.width},
        {"height", o.params.height},
        {"samples", samples},
        {"classifier", nlohmann::json::parse(pipeline::toJson(o.params.classifier))},
        {"classifier_fitted", fitted}};
    report.update(describeVolumeInput(*input));
    if (o.repeat > 1) {
        std::sort(times.begin(), times.end());
        report["renders"] = o.repeat;
        report["median_ms"] = times[times.size() / 2];
    }
    fmt::print("{}\n", report.dump());
    return kExitOk;
}

}  // namespace microvol::cli
