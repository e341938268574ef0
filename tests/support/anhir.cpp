#include "tests/support/anhir.h"

#include <cmath>
#include <fstream>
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

}  // namespace microvol::testing
