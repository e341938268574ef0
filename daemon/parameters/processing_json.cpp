#include "daemon/parameters/processing_json.h"

#include "daemon/parameters/catalog_json.h"

namespace microvol::daemon {

std::string processingJson(const ProcessingParameters& p) {
    nlohmann::json j = nlohmann::json::object();
    api::writeCatalogJson(processingFields(), p, j);
    if (p.zones) {
        j["zones"] = {{"table", p.zones->tableJson}};
    }
    if (p.segmentation) {
        auto& g = j["segmentation"] = nlohmann::json::object();
        api::writeCatalogJson(segmentationFields(), *p.segmentation, g);
        if (p.segmentation->threshold) {
            g["threshold"] = *p.segmentation->threshold;
        }
    }
    return j.dump();
}

ProcessingParameters processingFromJson(const std::string& text) {
    ProcessingParameters p;
    const auto j = nlohmann::json::parse(text, nullptr, false);
    if (!j.is_object()) {
        return p;
    }
    api::readCatalogJson(processingFields(), j, p);
    if (j.contains("zones") && j["zones"].is_object()) {
        p.zones = ZoneParameters{j["zones"].value("table", "")};
    }
    if (j.contains("segmentation") && j["segmentation"].is_object()) {
        const auto& g = j["segmentation"];
        SegmentationParameters s;
        api::readCatalogJson(segmentationFields(), g, s);
        if (g.contains("threshold") && g["threshold"].is_number_integer()) {
            s.threshold = g["threshold"].get<int>();
        }
        p.segmentation = s;
    }
    return p;
}

}  // namespace microvol::daemon
