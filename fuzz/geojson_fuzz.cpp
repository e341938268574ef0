// QuPath GeoJSON outlines rasterised with the paper's Table 1 (MapZones, `microvol zones`).
#include "fuzz/fuzz_input.h"
#include "pipeline/stages/zones.h"
#include "pipeline/stages/zones_geojson.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const auto table = *microvol::pipeline::zonePreset("table1", 8);
    (void)microvol::pipeline::rasterizeGeoJson(microvol::fuzz::textOf(data, size), table,
                                               cv::Size(64, 48));
    return 0;
}
