#pragma once

// The explicit table of built-in drivers (no self-registration: globals vanish from static
// libraries). Camera URIs are "<driver>:<target>", e.g. "replay:/data/series?fps=5".

#include <memory>
#include <string_view>
#include <vector>

#include "drivers/camera.h"

namespace microvol::drivers {

// The drivers built into this binary, in lookup order.
const std::vector<std::unique_ptr<Driver>>& builtInDrivers();

// Opens a camera by URI; an unknown driver is an error listing the built-in ones.
Result<std::unique_ptr<Camera>> openCamera(std::string_view uri);

}  // namespace microvol::drivers
