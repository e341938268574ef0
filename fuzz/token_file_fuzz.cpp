// The remote-access token file (YAML of hashed tokens).
#include "daemon/config/token_file.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    (void)microvol::daemon::parseTokenFile(std::string(microvol::fuzz::textOf(data, size)),
                                           "tokens.yaml");
    return 0;
}
