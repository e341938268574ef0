#pragma once

// A fixed table of enumerator <-> name pairs, for options given as words ("clahe", "dab").
// Explicit tables, not reflection: the table is the list of valid values, and an unknown name is
// an error that lists them (DESIGN.md rule 6).

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <utility>

#include "pipeline/core/error.h"

namespace microvol {

template <typename E, std::size_t N>
class EnumNames {
  public:
    constexpr explicit EnumNames(std::array<std::pair<E, std::string_view>, N> entries)
        : entries_(entries) {}

    // The name of `value`; empty if the table lacks it.
    constexpr std::string_view name(E value) const {
        for (const auto& [v, n] : entries_) {
            if (v == value) {
                return n;
            }
        }
        return {};
    }

    // Parses a name; the error reads "<what> '<text>' is unknown (valid: a, b, c)".
    Result<E> parse(std::string_view text, std::string_view what) const {
        for (const auto& [v, n] : entries_) {
            if (n == text) {
                return v;
            }
        }
        std::string valid;
        for (const auto& entry : entries_) {
            valid += (valid.empty() ? "" : ", ") + std::string(entry.second);
        }
        return fail(ErrorCode::InvalidArgument, "{} '{}' is unknown (valid: {})", what, text,
                    valid);
    }

  private:
    std::array<std::pair<E, std::string_view>, N> entries_;
};

}  // namespace microvol
