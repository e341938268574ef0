#pragma once

// Whether this build runs under AddressSanitizer (the debug preset). Its shadow memory, red
// zones and quarantine of freed blocks are resident too, so a bound on a process's resident
// memory is a figure of the release build: tests that check one skip it under ASan, after
// their other checks, saying so.

namespace microvol::testing {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif
#else
inline constexpr bool kAddressSanitizer = false;
#endif

// The message of the skip.
inline constexpr const char* kResidentMemoryUnderAsan =
    "resident memory under AddressSanitizer counts its shadow memory and quarantine, not the "
    "code's: the bound is checked in the release build";

}  // namespace microvol::testing
