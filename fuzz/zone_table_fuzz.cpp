// Zone tables (`--zone-table`, SetProcessing.zones, MapZones), validated for 8 and 16 bits.
#include "fuzz/fuzz_input.h"
#include "pipeline/stages/zones.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    auto table = microvol::pipeline::parseZoneTable(microvol::fuzz::textOf(data, size));
    if (table) {
        (void)microvol::pipeline::validate(*table, 255);
        (void)microvol::pipeline::validate(*table, 65535);
    }
    return 0;
}
