#include "tests/tools/synthetic_section.h"

#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace microvol::testing {

namespace {

constexpr double kFoldDarkening = 0.88;  // a double layer transmits less light
constexpr double kBladeLevel = 0.10;     // a blade line scrapes a dark groove into the section

struct Ellipse {
    cv::Point2d centre;
    cv::Size2d axes;
    double angleDeg;
};

bool overlaps(const Ellipse& a, const std::vector<Ellipse>& placed) {
    for (const auto& b : placed) {
        const double reach = std::max(a.axes.width, a.axes.height) +
                             std::max(b.axes.width, b.axes.height) + 3.0;  // keep a gap
        if (cv::norm(a.centre - b.centre) < reach) {
            return true;
        }
    }
    return false;
}

double scaleOf(PixelFormat format) {
    return format == PixelFormat::Mono16 ? 65535.0 : 255.0;
}

}  // namespace

int separatingThreshold(const SyntheticOptions& o) {
    // Midway between tissue and nuclei at mean illumination: the threshold an expert would pick
    // on the preview. The options keep the darkest fold tissue above it.
    return static_cast<int>(
        std::lround(0.5 * (o.tissueLevel + o.nucleusLevel) * scaleOf(o.format)));
}

SyntheticSection makeSyntheticSection(const SyntheticOptions& o) {
    cv::RNG rng(o.seed);
    const cv::Size size(o.width, o.height);
    SyntheticSection s;

    // Tissue: a large ellipse on glass, so part of the slice is empty background.
    s.tissueMask = cv::Mat::zeros(size, CV_8U);
    cv::ellipse(s.tissueMask, cv::Point(o.width / 2, o.height / 2),
                cv::Size(o.width * 45 / 100, o.height * 42 / 100), 10.0, 0, 360, cv::Scalar(255),
                cv::FILLED);

    // Nuclei: non-overlapping ellipses fully inside the tissue.
    std::vector<Ellipse> placed;
    for (int attempt = 0;
         attempt < o.nucleusCount * 50 && static_cast<int>(placed.size()) < o.nucleusCount;
         ++attempt) {
        Ellipse e{{rng.uniform(0.0, static_cast<double>(o.width)),
                   rng.uniform(0.0, static_cast<double>(o.height))},
                  {rng.uniform(o.minRadius, o.maxRadius), rng.uniform(o.minRadius, o.maxRadius)},
                  rng.uniform(0.0, 180.0)};
        const double r = std::max(e.axes.width, e.axes.height) + 2.0;
        const cv::Rect bounds(
            cv::Point(static_cast<int>(e.centre.x - r), static_cast<int>(e.centre.y - r)),
            cv::Point(static_cast<int>(e.centre.x + r), static_cast<int>(e.centre.y + r)));
        if ((bounds & cv::Rect(cv::Point(), size)) != bounds ||
            cv::countNonZero(s.tissueMask(bounds)) != bounds.area() || overlaps(e, placed)) {
            continue;
        }
        placed.push_back(e);
    }
    s.nucleiMask = cv::Mat::zeros(size, CV_8U);
    for (const auto& e : placed) {
        cv::ellipse(s.nucleiMask,
                    cv::RotatedRect(e.centre, e.axes * 2.0, static_cast<float>(e.angleDeg)),
                    cv::Scalar(255), cv::FILLED, cv::LINE_8);
    }

    // Artifacts: a fold band across the tissue and a thin blade line.
    s.artifactMask = cv::Mat::zeros(size, CV_8U);
    cv::Mat fold = cv::Mat::zeros(size, CV_8U);
    if (o.fold) {
        cv::line(fold, cv::Point(0, o.height * 30 / 100), cv::Point(o.width, o.height * 55 / 100),
                 cv::Scalar(255), std::max(4, o.height / 14));
        fold &= s.tissueMask;
        s.artifactMask |= fold;
    }
    cv::Mat blade = cv::Mat::zeros(size, CV_8U);
    if (o.bladeLine) {
        cv::line(blade, cv::Point(o.width * 10 / 100, 0), cv::Point(o.width * 70 / 100, o.height),
                 cv::Scalar(255), 1, cv::LINE_8);
        blade &= s.tissueMask;
        s.artifactMask |= blade;
    }

    // Intensity in [0, 1]: glass, tissue, nuclei, fold, blade line; then optics blur,
    // illumination and noise.
    cv::Mat level(size, CV_32F, cv::Scalar(o.glassLevel));
    level.setTo(cv::Scalar(o.tissueLevel), s.tissueMask);
    level.setTo(cv::Scalar(o.nucleusLevel), s.nucleiMask);
    cv::Mat folded;
    cv::multiply(level, cv::Scalar(kFoldDarkening), folded);
    folded.copyTo(level, fold);
    level.setTo(cv::Scalar(kBladeLevel), blade);
    cv::GaussianBlur(level, level, cv::Size(5, 5), 0.8);
    cv::Mat illumination(size, CV_32F);
    for (int x = 0; x < o.width; ++x) {
        const double t = o.width > 1 ? static_cast<double>(x) / (o.width - 1) : 0.5;
        illumination.col(x).setTo(cv::Scalar(1.0 + o.illuminationAmplitude * (2.0 * t - 1.0)));
    }
    cv::multiply(level, illumination, level);

    const double scale = scaleOf(o.format);
    const int depth = o.format == PixelFormat::Mono16 ? CV_16U : CV_8U;
    const int channels = o.format == PixelFormat::RGB8 ? 3 : 1;
    std::vector<cv::Mat> planes;
    // RGB: pink tissue and bluish nuclei whose luma stays close to the gray level.
    const std::array<double, 3> tissueTint{1.08, 0.95, 1.05};
    const std::array<double, 3> nucleusTint{0.85, 0.95, 1.45};
    for (int c = 0; c < channels; ++c) {
        cv::Mat plane = level.clone();
        if (channels == 3) {
            cv::Mat tinted;
            cv::multiply(plane, cv::Scalar(tissueTint[static_cast<std::size_t>(c)]), tinted);
            tinted.copyTo(plane, s.tissueMask & ~s.nucleiMask);
            cv::multiply(level, cv::Scalar(nucleusTint[static_cast<std::size_t>(c)]), tinted);
            tinted.copyTo(plane, s.nucleiMask);
        }
        cv::Mat noise(size, CV_32F);
        rng.fill(noise, cv::RNG::NORMAL, 0.0, o.noiseSigma);
        plane += noise;
        cv::Mat samples;
        plane.convertTo(samples, depth, scale);  // saturating
        planes.push_back(samples);
    }
    cv::merge(planes, s.image);
    return s;
}

}  // namespace microvol::testing
