#pragma once

// Registered slices placed on the reference slice's canvas, the step before a Volume: each
// slice is warped with its transform (uncovered canvas becomes white: glass, no tissue), its
// nuclei mask and zone labels by nearest neighbour. A volume then takes gray slices as its
// density directly (8- or 16-bit) and RGB slices as 8-bit luma density plus their colours; the
// labels become its label channels (volume.h), 0 for a slice without them.

#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/transform.h"
#include "pipeline/register/warp.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

struct StackSlice {
    cv::Mat image;            // pipeline image (Mono8, Mono16 or RGB8)
    cv::Mat nuclei;           // optional CV_8UC1 nuclei mask (0/255), same size
    cv::Mat zones;            // optional CV_8UC1 zone labels (0 = outside every zone), same size
    double thicknessUm = 0;   // > 0
    Transform2D toReference;  // maps this slice into the reference canvas
};

struct StackParams {
    cv::Size canvas;         // the reference slice's size
    double pixelSizeUm = 0;  // > 0
    Interpolation interpolation = Interpolation::Linear;
};

// One slice placed on the reference canvas: its image warped (uncovered canvas white), and its
// label planes by nearest neighbour (empty where the slice has none). Every volume of a series is
// made of these, one slice at a time (the offline build and batch, series_volume.h; the live
// volume, live_stack.h).
struct PlacedPlanes {
    cv::Mat image;  // the slice's format; the density is grayOf(image) (image.h)
    cv::Mat nuclei;
    cv::Mat zones;
};
Result<PlacedPlanes> placeOnCanvas(const StackSlice& slice, const StackParams& params);

}  // namespace microvol::pipeline
