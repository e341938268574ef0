#pragma once

// The bundled DeepSlice sections (tests/data/deepslice-glta) by their number.

#include <string>

#include <opencv2/core.hpp>

#include "pipeline/io/image_file.h"
#include "tests/support/test_data.h"

namespace microvol::testing {

// Section `number` ("064") of animal 2568 as read (8-bit RGB); empty when it cannot be read.
inline cv::Mat sampleSection(const std::string& number) {
    auto image =
        pipeline::readImage(sampleSeriesDir() / ("641_2002_2568_NM01_s" + number + ".png"));
    return image ? *image : cv::Mat();
}

}  // namespace microvol::testing
