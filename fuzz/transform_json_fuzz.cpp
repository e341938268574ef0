// Transform JSON (SetTransform, `register --init`, the catalog), displacement fields included;
// what parses is written back and parsed again (the round trip the catalog relies on).
#include "fuzz/fuzz_input.h"
#include "pipeline/register/transform.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    auto transform = microvol::pipeline::transformFromJson(microvol::fuzz::textOf(data, size));
    if (transform) {
        (void)microvol::pipeline::transformFromJson(microvol::pipeline::toJson(*transform));
    }
    return 0;
}
