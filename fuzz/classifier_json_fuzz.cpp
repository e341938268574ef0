// Classifier JSON (`render --classifier-file`, RenderParameters.classifier_json), round trip.
#include "fuzz/fuzz_input.h"
#include "pipeline/render/classifier_json.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    auto classifier = microvol::pipeline::classifierFromJson(microvol::fuzz::textOf(data, size));
    if (classifier) {
        (void)microvol::pipeline::classifierFromJson(microvol::pipeline::toJson(*classifier));
    }
    return 0;
}
