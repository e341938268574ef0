#include "pipeline/volume/slice_stack.h"

#include <algorithm>
#include <array>

#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"

namespace microvol::pipeline {

Result<Volume> assembleVolume(std::vector<StackSlice> slices, const StackParams& params) {
    if (slices.empty()) {
        return fail(ErrorCode::InvalidArgument, "stack: no slices");
    }
    const int type = slices.front().image.type();
    std::vector<double> thicknesses;
    for (std::size_t k = 0; k < slices.size(); ++k) {
        const auto& s = slices[k];
        if (auto ok = checkImage(s.image, fmt::format("slice {}", k)); !ok) {
            return tl::unexpected(ok.error());
        }
        if (s.image.type() != type) {
            return fail(ErrorCode::InvalidArgument,
                        "slice {}: pixel format differs from slice 0 (one series, one format)", k);
        }
        for (const cv::Mat* labels : {&s.nuclei, &s.zones}) {
            if (!labels->empty() &&
                (labels->type() != CV_8UC1 || labels->size() != s.image.size())) {
                return fail(ErrorCode::InvalidArgument,
                            "slice {}: {} must be 8-bit labels of the slice's size", k,
                            labels == &s.nuclei ? "the nuclei mask" : "the zone labels");
            }
        }
        thicknesses.push_back(s.thicknessUm);
    }
    // Checked before anything is warped: a volume over the limits costs no placement.
    if (auto ok =
            Volume::checkShape(params.canvas.width, params.canvas.height, thicknesses,
                               type == CV_16UC1 ? 16 : 8, params.pixelSizeUm, params.pixelSizeUm);
        !ok) {
        return tl::unexpected(ok.error());
    }
    const bool colour = type == CV_8UC3;
    const auto labelsOf = [](const auto& s, LabelChannel channel) -> const cv::Mat& {
        return channel == LabelChannel::Nuclei ? s.nuclei : s.zones;
    };
    // A label channel exists when any slice has it; the slices without it share one zero plane.
    std::array<bool, kLabelChannels.size()> hasLabels{};
    for (const LabelChannel channel : kLabelChannels) {
        hasLabels[static_cast<std::size_t>(channel)] =
            std::any_of(slices.begin(), slices.end(),
                        [&](const StackSlice& s) { return !labelsOf(s, channel).empty(); });
    }
    const cv::Mat noLabels = cv::Mat::zeros(params.canvas, CV_8UC1);
    Volume::Planes planes;
    for (std::size_t k = 0; k < slices.size(); ++k) {
        auto placed = placeOnCanvas(slices[k], params);
        if (!placed) {
            return tl::unexpected(placed.error().withContext(fmt::format("slice {}", k)));
        }
        slices[k] = {};  // its unplaced planes go now (freed where the caller moved them in)
        planes.density.push_back(grayOf(placed->image));
        if (colour) {
            planes.colour.push_back(placed->image);
        }
        for (const LabelChannel channel : kLabelChannels) {
            const auto c = static_cast<std::size_t>(channel);
            const cv::Mat& labels = labelsOf(*placed, channel);
            if (hasLabels[c]) {
                planes.labels[c].push_back(labels.empty() ? noLabels : labels);
            }
        }
    }
    return Volume::fromPlanes(std::move(planes), std::move(thicknesses), params.pixelSizeUm,
                              params.pixelSizeUm);
}

Result<PlacedPlanes> placeOnCanvas(const StackSlice& slice, const StackParams& params) {
    auto warped = warpToReference(slice.image, slice.toReference, params.canvas,
                                  {params.interpolation, -1.0});
    if (!warped) {
        return tl::unexpected(warped.error());
    }
    PlacedPlanes placed{std::move(*warped), {}, {}};
    for (auto [labels, out] :
         {std::pair{&slice.nuclei, &placed.nuclei}, {&slice.zones, &placed.zones}}) {
        if (labels->empty()) {
            continue;
        }
        auto warpedLabels = warpToReference(*labels, slice.toReference, params.canvas,
                                            {Interpolation::Nearest, 0.0});
        if (!warpedLabels) {
            return tl::unexpected(warpedLabels.error());
        }
        *out = std::move(*warpedLabels);
    }
    return placed;
}

}  // namespace microvol::pipeline
