#include "tests/tools/synthetic_volume.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace microvol::testing {

pipeline::Volume makeSyntheticVolume(const SyntheticVolumeOptions& o) {
    auto volume = *pipeline::Volume::create(
        o.width, o.height, std::vector<double>(static_cast<std::size_t>(o.depth), o.thicknessUm), 8,
        o.pixelSizeUm, o.pixelSizeUm);
    cv::RNG rng(o.seed);
    struct Nucleus {
        cv::Point3d centre;  // µm
        double radius;       // µm
    };
    const cv::Point3d extent(o.width * o.pixelSizeUm, o.height * o.pixelSizeUm,
                             o.depth * o.thicknessUm);
    std::vector<Nucleus> nuclei;
    for (int i = 0; i < o.nuclei; ++i) {
        nuclei.push_back({{rng.uniform(0.2, 0.8) * extent.x, rng.uniform(0.2, 0.8) * extent.y,
                           rng.uniform(0.15, 0.85) * extent.z},
                          rng.uniform(0.012, 0.025) * std::min(extent.x, extent.y)});
    }
    cv::Mat texture(o.height, o.width, CV_32F);
    for (int z = 0; z < o.depth; ++z) {
        const double zc = (z + 0.5) * o.thicknessUm;
        const double dz = (zc - extent.z / 2) / (extent.z * 0.48);
        cv::Mat slice = volume.slice(z);
        slice.setTo(cv::Scalar(248));
        if (std::abs(dz) < 1.0) {
            const double scale = std::sqrt(1.0 - dz * dz);
            const cv::Size axes(static_cast<int>(o.width * 0.45 * scale),
                                static_cast<int>(o.height * 0.42 * scale));
            cv::ellipse(slice, cv::Point(o.width / 2, o.height / 2), axes, 15.0, 0, 360,
                        cv::Scalar(170), cv::FILLED);
            rng.fill(texture, cv::RNG::NORMAL, 0.0, 12.0);
            cv::GaussianBlur(texture, texture, cv::Size(0, 0), 2.0);
            cv::Mat inside = slice < 200;
            cv::Mat textured;
            slice.convertTo(textured, CV_32F);
            textured += texture;
            textured.convertTo(textured, CV_8U);
            textured.copyTo(slice, inside);
        }
        for (const auto& n : nuclei) {
            const double d = zc - n.centre.z;
            if (std::abs(d) < n.radius) {
                const double r = std::sqrt(n.radius * n.radius - d * d) / o.pixelSizeUm;
                cv::circle(slice,
                           cv::Point(static_cast<int>(n.centre.x / o.pixelSizeUm),
                                     static_cast<int>(n.centre.y / o.pixelSizeUm)),
                           static_cast<int>(r), cv::Scalar(35), cv::FILLED, cv::LINE_AA);
            }
        }
    }
    return volume;
}

}  // namespace microvol::testing
