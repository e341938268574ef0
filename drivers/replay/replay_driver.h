#pragma once

// The replay driver: image files played as if a camera produced them (tests, demos,
// re-processing). URI: replay:PATH[?fps=F&loop=0|1&fault=KIND@N,...] where PATH is a directory
// (its TIFF/PNG/JPEG files in natural name order), one image file, or a multi-page TIFF (each page
// a frame). fps = 0 (default) delivers as fast as grab() is called; loop=1 starts over at the end
// (sequence numbers keep counting), otherwise the stream ends and grab() times out like a camera
// that is no longer triggered. A stop and start (new settings) goes on with the same file, its
// sequence numbers from 0 again; a camera opened anew starts at the first file. preview() shows
// the file the next grab delivers without taking it. There is no exposure or gain to set:
// validate() adjusts both to 0.
//
// Fault injection, each at the frame with sequence number N (counted from 0 per start):
//   drop@N        frame N is lost: the next delivered frame jumps a sequence number
//   stall@N       nothing arrives for one grab() (Timeout), then frame N
//   corrupt@N     frame N arrives corrupt (DataLoss), as a truncated file would
//   disconnect@N  the camera goes away (Unavailable) before frame N; reopen to recover
//
// Sidecar: a "replay.json" in the directory gives per-file section thickness and pixel size,
// copied into the frames' hints: {"default": {"thickness_um": 5, "pixel_size_um": 0.65},
// "files": {"s004.png": {"thickness_um": 7}}}.
//
// Whole-slide images (whole_slide.h: SVS, NDPI, pyramidal TIFF, ...) play as one frame each, read
// at the sidecar's pixel_size_um, or without one at the slide's finest level that fits the image
// limits, whose pixel size (from the slide's metadata) the frame then carries. Like every replayed
// stream, all of a directory's sections must have the first's size.

#include <memory>

#include "drivers/camera.h"

namespace microvol::drivers {

std::unique_ptr<Driver> makeReplayDriver();

}  // namespace microvol::drivers
