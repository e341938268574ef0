#include "daemon/store/processing_fields.h"

#include <nlohmann/json.hpp>

namespace microvol::daemon {

const std::vector<ProcessingField>& processingFields() {
    using P = ProcessingParameters;
    static const std::vector<ProcessingField> fields{
        {"median", +[](P& p) -> int& { return p.medianSize; }},
        {"contrast", +[](P& p) -> std::string& { return p.contrast; }},
        {"registration", +[](P& p) -> std::string& { return p.registration; }},
        {"min_scale", +[](P& p) -> double& { return p.bounds.minScale; }},
        {"max_scale", +[](P& p) -> double& { return p.bounds.maxScale; }},
        {"max_anisotropy", +[](P& p) -> double& { return p.bounds.maxAnisotropy; }},
        {"max_skew", +[](P& p) -> double& { return p.bounds.maxSkew; }},
        {"mirror", +[](P& p) -> bool& { return p.considerMirror; }},
        {"accept_score", +[](P& p) -> double& { return p.acceptScore; }},
    };
    return fields;
}

std::string processingJson(const ProcessingParameters& parameters) {
    ProcessingParameters p = parameters;  // the table's references are to a mutable record
    nlohmann::json j = nlohmann::json::object();
    for (const ProcessingField& field : processingFields()) {
        std::visit([&](auto ref) { j[std::string(field.name)] = ref(p); }, field.ref);
    }
    if (p.zones) {
        j["zones"] = {{"table", p.zones->tableJson}};
    }
    if (p.segmentation) {
        const auto& g = *p.segmentation;
        j["segmentation"] = {{"channel", g.channel},
                             {"invert", g.invert},
                             {"disk", g.diskDiameter},
                             {"min_size", g.minSize},
                             {"mark_value", g.markValue}};
        if (g.threshold) {
            j["segmentation"]["threshold"] = *g.threshold;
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
    for (const ProcessingField& field : processingFields()) {
        std::visit(
            [&](auto ref) {
                auto& value = ref(p);
                value = j.value(std::string(field.name), value);
            },
            field.ref);
    }
    if (j.contains("zones") && j["zones"].is_object()) {
        p.zones = ZoneParameters{j["zones"].value("table", "")};
    }
    if (j.contains("segmentation") && j["segmentation"].is_object()) {
        const auto& g = j["segmentation"];
        SegmentationParameters s;
        if (g.contains("threshold") && g["threshold"].is_number_integer()) {
            s.threshold = g["threshold"].get<int>();
        }
        s.channel = g.value("channel", s.channel);
        s.invert = g.value("invert", s.invert);
        s.diskDiameter = g.value("disk", s.diskDiameter);
        s.minSize = g.value("min_size", s.minSize);
        s.markValue = g.value("mark_value", s.markValue);
        p.segmentation = s;
    }
    return p;
}

}  // namespace microvol::daemon
