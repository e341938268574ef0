#include "tests/support/anhir.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>

#include "tests/support/test_data.h"

namespace microvol::testing {

std::vector<cv::Point2d> readAnhirLandmarks(const std::filesystem::path& csv) {
    std::ifstream in(csv);
    std::string line;
    std::getline(in, line);  // header
    std::vector<cv::Point2d> points;
    while (std::getline(in, line)) {
        std::stringstream fields(line);
        std::string index;
        std::string x;
        std::string y;
        std::getline(fields, index, ',');
        std::getline(fields, x, ',');
        std::getline(fields, y, ',');
        points.emplace_back(std::stod(x) / 10.0, std::stod(y) / 10.0);
    }
    return points;
}

namespace {

const std::vector<std::string>& anhirStains() {
    static const std::vector<std::string> stains = {"He", "CD31-3", "proSPC-4", "Cc10-5", "Ki67-7"};
    return stains;
}

AnhirPair anhirPair(const std::string& referenceStain, const std::string& movingStain) {
    const auto dir = testDataDir() / "anhir-lung-lesion-3";
    AnhirPair p;
    p.referenceName = "29-041-Izd2-w35-" + referenceStain + "-les3";
    p.movingName = "29-041-Izd2-w35-" + movingStain + "-les3";
    p.referenceImage = dir / "scale-5pc" / (p.referenceName + ".jpg");
    p.movingImage = dir / "scale-5pc" / (p.movingName + ".jpg");
    p.referencePoints =
        readAnhirLandmarks(dir / "landmarks-scale-50pc" / "user-PS" / (p.referenceName + ".csv"));
    p.movingPoints =
        readAnhirLandmarks(dir / "landmarks-scale-50pc" / "user-PS" / (p.movingName + ".csv"));
    return p;
}

}  // namespace

std::vector<AnhirPair> anhirConsecutivePairs() {
    const auto& stains = anhirStains();
    std::vector<AnhirPair> pairs;
    for (std::size_t i = 1; i < stains.size(); ++i) {
        pairs.push_back(anhirPair(stains[i - 1], stains[i]));
    }
    return pairs;
}

std::vector<AnhirPair> anhirAllPairs() {
    const auto& stains = anhirStains();
    std::vector<AnhirPair> pairs;
    for (const auto& reference : stains) {
        for (const auto& moving : stains) {
            if (reference != moving) {
                pairs.push_back(anhirPair(reference, moving));
            }
        }
    }
    return pairs;
}

std::vector<double> landmarkErrors(const AnhirPair& pair, const pipeline::Transform2D& transform) {
    std::vector<double> errors;
    for (std::size_t k = 0; k < pair.movingPoints.size() && k < pair.referencePoints.size(); ++k) {
        cv::Point2d p = pair.referencePoints[k];
        if (transform.elastic) {
            p += transform.elastic->at(p);
        }
        errors.push_back(cv::norm(p - transform.apply(pair.movingPoints[k])));
    }
    return errors;
}

pipeline::Transform2D bestAffineOfLandmarks(const AnhirPair& pair) {
    const int n = static_cast<int>(std::min(pair.movingPoints.size(), pair.referencePoints.size()));
    cv::Mat a(n, 3, CV_64F);
    cv::Mat b(n, 2, CV_64F);
    for (int k = 0; k < n; ++k) {
        const auto i = static_cast<std::size_t>(k);
        a.at<double>(k, 0) = pair.movingPoints[i].x;
        a.at<double>(k, 1) = pair.movingPoints[i].y;
        a.at<double>(k, 2) = 1;
        b.at<double>(k, 0) = pair.referencePoints[i].x;
        b.at<double>(k, 1) = pair.referencePoints[i].y;
    }
    cv::Mat x;
    cv::solve(a, b, x, cv::DECOMP_SVD);
    return pipeline::Transform2D(cv::Matx23d(x.at<double>(0, 0), x.at<double>(1, 0),
                                             x.at<double>(2, 0), x.at<double>(0, 1),
                                             x.at<double>(1, 1), x.at<double>(2, 1)));
}

double meanOf(const std::vector<double>& values) {
    return values.empty() ? 0.0
                          : std::accumulate(values.begin(), values.end(), 0.0) /
                                static_cast<double>(values.size());
}

double medianOf(std::vector<double> values) {
    if (values.empty()) {
        return 0.0;
    }
    const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
    std::nth_element(values.begin(), middle, values.end());
    if (values.size() % 2 == 1) {
        return *middle;
    }
    return 0.5 * (*middle + *std::max_element(values.begin(), middle));
}

}  // namespace microvol::testing
