#pragma once

// The ANHIR lung-lesion-3 sections in tests/data: consecutive pairs with their landmarks, for
// target-registration-error tests and benchmarks.

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/register/transform.h"

namespace microvol::testing {

struct AnhirPair {
    std::string referenceName;  // e.g. "29-041-Izd2-w35-He-les3"
    std::string movingName;
    std::filesystem::path referenceImage;
    std::filesystem::path movingImage;
    std::vector<cv::Point2d> referencePoints;  // in 5 % image px, pixel centres at integers
    std::vector<cv::Point2d> movingPoints;     // same index = same structure
};

// Landmarks of one CSV (" ,X,Y" rows at 50 % scale), divided by 10 for the 5 % images.
std::vector<cv::Point2d> readAnhirLandmarks(const std::filesystem::path& csv);

// The four consecutive pairs in cutting order (H&E, CD31-3, proSPC-4, Cc10-5, Ki67-7), each
// moving section registered to the one before it; landmarks of annotator user-PS.
std::vector<AnhirPair> anhirConsecutivePairs();

// Every ordered pair of the five sections (20): each stain registered to every other, as ANHIR
// evaluates them.
std::vector<AnhirPair> anhirAllPairs();

// Landmark errors of a transform (moving -> reference, its displacement field included), in
// reference px: for each landmark pair, the distance between the reference landmark p moved by
// the field, p + d(p), and the affine image of the moving landmark, A(q) (displacement_field.h:
// the refined slice shows at p what the affine shows at p + d(p)). Without a field: |p − A(q)|.
std::vector<double> landmarkErrors(const AnhirPair& pair, const pipeline::Transform2D& transform);
double meanOf(const std::vector<double>& values);
// The least-squares affine (moving -> reference) of a pair's landmarks themselves: the best any
// affine registration can reach on them, computed without the images (normal equations).
pipeline::Transform2D bestAffineOfLandmarks(const AnhirPair& pair);
double medianOf(std::vector<double> values);

}  // namespace microvol::testing
