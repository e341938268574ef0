// The replay camera's replay.json sidecar, and its hints for a few file names.
#include "drivers/replay/replay_hints.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    auto hints =
        microvol::drivers::ReplayHints::parse(microvol::fuzz::textOf(data, size), "replay.json");
    if (hints) {
        for (const char* name : {"s001.png", "a", ""}) {
            (void)hints->hint(name, "thickness_um");
            (void)hints->hint(name, "pixel_size_um");
        }
    }
    return 0;
}
