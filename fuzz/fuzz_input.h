#pragma once

// libFuzzer's bytes as text, for the parser targets. Each target feeds one parser or decoder
// everything libFuzzer makes up; a crash, an uncaught exception, a sanitizer report or a hang is
// a finding. Results are ignored: an error is the right answer to most inputs.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace microvol::fuzz {

inline std::string_view textOf(const std::uint8_t* data, std::size_t size) {
    return {reinterpret_cast<const char*>(data), size};
}

}  // namespace microvol::fuzz
