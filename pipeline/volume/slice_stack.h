#pragma once

// Stacking registered slices into a Volume: every slice is warped onto the reference slice's
// canvas with its transform; gray slices give the density directly (8- or 16-bit), RGB slices
// give 8-bit luma density plus their colours. Uncovered canvas becomes white (glass: no tissue).
// Nuclei masks and zone labels become the volume's label channels (volume.h), warped by nearest
// neighbour; a channel exists when any slice has it (slices without it: 0).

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

// All slices must share one pixel format. Errors name the slice. Each slice's planes are let go
// as soon as it is placed, so a caller that moves its slices in (and keeps no other reference)
// holds about one copy of the series at the peak, not the slices and the volume side by side.
Result<Volume> assembleVolume(std::vector<StackSlice> slices, const StackParams& params);

// One slice as assembleVolume places it on the canvas: its image warped (uncovered canvas white),
// and its label planes by nearest neighbour (empty where the slice has none). For stacking a
// series one slice at a time (a batch writing its volume to OME-Zarr) with the same voxels.
struct PlacedPlanes {
    cv::Mat image;  // the slice's format; the density is grayOf(image) (image.h)
    cv::Mat nuclei;
    cv::Mat zones;
};
Result<PlacedPlanes> placeOnCanvas(const StackSlice& slice, const StackParams& params);

}  // namespace microvol::pipeline
