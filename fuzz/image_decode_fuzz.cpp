// Image decoding as ImportSlice, the CLI and the replay camera do it (decodeImage: TIFF, PNG,
// JPEG; completeness and size checks before decoding). Every page of a multi-page TIFF. Images
// over 16 MiB decoded are refused here (the limit path), so the time goes to parsing.
#include "fuzz/fuzz_input.h"
#include "pipeline/io/image_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const auto bytes = microvol::fuzz::textOf(data, size);
    for (int page = 0; page < 3; ++page) {
        if (!microvol::pipeline::decodeImage(bytes, "fuzz", page, 16u << 20)) {
            break;
        }
    }
    return 0;
}
