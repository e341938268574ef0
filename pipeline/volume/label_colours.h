#pragma once

// The colours of the label channels, one table for every consumer: renders coloured by labels
// (renderer.h ColourSource::Nuclei / Zones) and the OME-Zarr label metadata (image-label colors),
// so a viewer of the export shows what microvol's renders show.
//   nuclei: red, as the paper marks them on gray sections;
//   zones:  label k takes entry (k - 1) of an 8-colour table, repeating.

#include <array>
#include <cstdint>

#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

// RGB, 0..255. label must be > 0 (0 is "no label" and has no colour).
std::array<std::uint8_t, 3> labelColour(LabelChannel channel, int label);

}  // namespace microvol::pipeline
