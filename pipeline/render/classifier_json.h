#pragma once

// The JSON form of a classifier (classifier.h), one form for everything that carries one: the
// CLI's `render --classifier-file`, the Render RPC's `classifier_json`, and the classifier a
// render reports it used (so that a fitted one can be reproduced):
//   {"kind": "density", "density": {"l_inf": 20, "l_sup": 200, "l": 120, "exp_constant": 10,
//        "opacity_scale": 1, "dense_colour": [r, g, b], "light_colour": [r, g, b]}}
//   {"kind": "levoy", "levoy": {"gradient_threshold": 0.5, "surfaces": [{"value": 60,
//        "opacity": 0.8, "width": 2, "colour": [r, g, b]}, ...]}}
//   {"kind": "drebin", "drebin": {"materials": [{"name": "nucleus", "a": 0, "b": 0, "c": 30,
//        "d": 50, "opacity": 0.9, "colour": [r, g, b]}, ...]}}
// Levels on the 0–255 scale, colours in [0, 1]. Reading: "kind" is required; every other field
// is optional and defaults as in classifier.h; the result is validated.

#include <string>
#include <string_view>

#include "pipeline/core/error.h"
#include "pipeline/render/classifier.h"

namespace microvol::pipeline {

// The kind's own section only (the others do not affect the render).
std::string toJson(const ClassifierParams& params);
Result<ClassifierParams> classifierFromJson(std::string_view json);

}  // namespace microvol::pipeline
