// microvold.yaml, as microvold reads it at startup.
#include "daemon/config/daemon_config.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    (void)microvol::daemon::parseConfig(std::string(microvol::fuzz::textOf(data, size)),
                                        "microvold.yaml");
    return 0;
}
