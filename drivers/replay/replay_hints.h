#pragma once

// replay.json, the replay camera's sidecar: per-file section thickness and pixel size, e.g.
//     {"default": {"thickness_um": 5, "pixel_size_um": 0.65},
//      "files": {"s012.tif": {"thickness_um": 7}}}
// Strict: an object of objects; every hint a finite number > 0 (µm). Errors name the file and
// the key ("replay: d/replay.json: files."s012.tif".thickness_um must be a number > 0 (µm), got
// "x"").

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "pipeline/core/error.h"

namespace microvol::drivers {

class ReplayHints {
  public:
    // `text`: the file's contents ("" when there is none: no hints); `where` names it.
    static Result<ReplayHints> parse(std::string_view text, const std::string& where);

    // `key` ("thickness_um", "pixel_size_um") for the file called `name`: its own, else the
    // default, else 0 (no hint).
    Result<double> hint(const std::string& name, const char* key) const;

  private:
    nlohmann::json sidecar_ = nlohmann::json::object();
    std::string where_;
};

}  // namespace microvol::drivers
