#include "pipeline/render/fitted_classifier.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

namespace microvol::pipeline {

namespace {

// Gray levels between the means of tissue and glass below which there is no tissue to fit (a
// glass-only or flat field: Otsu would split one population in two). Stained tissue on glass
// sits 40-150 levels below it in the data here.
constexpr double kMinContrast = 16.0;

// The level below which `fraction` of the counts in bins [0, end) lie.
double percentile(const GrayHistogram& h, int end, double fraction) {
    const double total = std::accumulate(h.begin(), h.begin() + end, 0.0);
    double below = 0;
    for (int level = 0; level < end; ++level) {
        below += h[static_cast<std::size_t>(level)];
        if (below >= fraction * total) {
            return level;
        }
    }
    return end - 1;
}

// Otsu's threshold: the split maximising the between-class variance; levels >= it are bright.
int otsuSplit(const GrayHistogram& h) {
    const double total = std::accumulate(h.begin(), h.end(), 0.0);
    double sumAll = 0;
    for (int level = 0; level < 256; ++level) {
        sumAll += level * h[static_cast<std::size_t>(level)];
    }
    double weightDark = 0;
    double sumDark = 0;
    double best = -1;
    int split = 128;
    for (int level = 0; level < 255; ++level) {
        weightDark += h[static_cast<std::size_t>(level)];
        sumDark += level * h[static_cast<std::size_t>(level)];
        const double weightBright = total - weightDark;
        if (weightDark <= 0 || weightBright <= 0) {
            continue;
        }
        const double meanDark = sumDark / weightDark;
        const double meanBright = (sumAll - sumDark) / weightBright;
        const double between = weightDark * weightBright * std::pow(meanDark - meanBright, 2);
        if (between > best) {
            best = between;
            split = level + 1;
        }
    }
    return split;
}

}  // namespace

GrayHistogram grayHistogram(const cv::Mat& slice) {
    // Integer counts (a double incremented per pixel serialises on runs of one value: the
    // glass), in four tables, so that neighbouring pixels of one value do not wait on each other.
    std::array<std::array<std::uint64_t, 256>, 4> counts{};
    const auto count = [&]<typename T, unsigned kDivisor>() {
        for (int y = 0; y < slice.rows; ++y) {
            const auto* row = slice.ptr<T>(y);
            for (int x = 0; x < slice.cols; ++x) {
                ++counts[static_cast<std::size_t>(x) & 3u][row[x] / kDivisor];
            }
        }
    };
    if (slice.depth() == CV_16U) {
        count.operator()<std::uint16_t, 257u>();  // 0-255 scale
    } else {
        count.operator()<std::uint8_t, 1u>();
    }
    GrayHistogram h{};
    for (std::size_t i = 0; i < h.size(); ++i) {
        h[i] = static_cast<double>(counts[0][i] + counts[1][i] + counts[2][i] + counts[3][i]);
    }
    return h;
}

GrayHistogram grayHistogram(const Volume& volume) {
    GrayHistogram h{};
    for (int z = 0; z < volume.depth(); ++z) {
        h = h + grayHistogram(volume.slice(z));
    }
    return h;
}

GrayHistogram operator+(const GrayHistogram& a, const GrayHistogram& b) {
    GrayHistogram out;
    for (std::size_t i = 0; i < out.size(); ++i) {
        out[i] = a[i] + b[i];
    }
    return out;
}

GrayHistogram operator-(const GrayHistogram& a, const GrayHistogram& b) {
    GrayHistogram out;
    for (std::size_t i = 0; i < out.size(); ++i) {
        out[i] = a[i] - b[i];
    }
    return out;
}

std::optional<TissueLevels> tissueLevels(const GrayHistogram& h) {
    const double total = std::accumulate(h.begin(), h.end(), 0.0);
    if (total <= 0) {
        return std::nullopt;
    }
    const int split = otsuSplit(h);
    const double tissue = std::accumulate(h.begin(), h.begin() + split, 0.0);
    if (tissue < 0.001 * total || tissue >= total) {
        return std::nullopt;
    }
    // Two populations, not one split in half: their means at least kMinContrast levels apart.
    double darkSum = 0;
    double brightSum = 0;
    for (int level = 0; level < 256; ++level) {
        (level < split ? darkSum : brightSum) += level * h[static_cast<std::size_t>(level)];
    }
    if (brightSum / (total - tissue) - darkSum / tissue < kMinContrast) {
        return std::nullopt;
    }
    TissueLevels levels;
    levels.glass = split;
    levels.darkest = percentile(h, split, 0.01);
    levels.median = percentile(h, split, 0.5);
    levels.tissueFraction = tissue / total;
    if (!(levels.glass > levels.darkest)) {
        return std::nullopt;
    }
    return levels;
}

ClassifierParams fittedClassifier(ClassifierKind kind, const TissueLevels& t) {
    ClassifierParams p;
    p.kind = kind;
    switch (kind) {
        case ClassifierKind::Density: {
            auto& d = p.density;
            d.lInf = t.darkest;
            d.lSup = t.glass;
            d.l = std::max(1.0, t.median);
            // α(f) = exp(−f² / (k L / 2)) = 0.5 at f = L: k = 2 L / ln 2.
            d.expConstant = 2.0 * d.l / std::log(2.0);
            d.opacityScale = 0.5;
            break;
        }
        case ClassifierKind::Levoy:
            p.levoy.surfaces.front().value = 0.5 * (t.median + t.glass);
            break;
        case ClassifierKind::Drebin: {
            // The paper's materials span nuclei at 0 to air from 215 (drebinPaperMaterials); the
            // ends of the scale stay where they are (everything darker is nucleus, everything
            // brighter air).
            const double scale = (t.glass - t.darkest) / 215.0;
            const auto map = [&](double level) {
                if (level <= 0 || level >= 255) {
                    return level;
                }
                return std::clamp(t.darkest + level * scale, 0.0, 255.0);
            };
            for (Material m : drebinPaperMaterials()) {
                m.a = map(m.a);
                m.b = map(m.b);
                m.c = map(m.c);
                m.d = map(m.d);
                p.drebin.materials.push_back(m);
            }
            break;
        }
    }
    return p;
}

}  // namespace microvol::pipeline
