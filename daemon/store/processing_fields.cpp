#include "daemon/store/processing_fields.h"

#include <nlohmann/json.hpp>

namespace microvol::daemon {

namespace {

// Every field of `table` into `j` under its catalog key.
template <typename Record>
void writeJson(const std::vector<RecordField<Record>>& table, const Record& record,
               nlohmann::json& j) {
    Record r = record;  // the table's references are to a mutable record
    for (const auto& field : table) {
        std::visit([&](auto ref) { j[std::string(field.catalog)] = ref(r); }, field.ref);
    }
}

// The fields of `table` that `j` holds (a key missing: the record's value stays).
template <typename Record>
void readJson(const std::vector<RecordField<Record>>& table, const nlohmann::json& j,
              Record& record) {
    for (const auto& field : table) {
        std::visit(
            [&](auto ref) {
                auto& value = ref(record);
                value = j.value(std::string(field.catalog), value);
            },
            field.ref);
    }
}

}  // namespace

const std::vector<ProcessingField>& processingFields() {
    using P = ProcessingParameters;
    static const std::vector<ProcessingField> fields{
        {"median", "median", +[](P& p) -> int& { return p.medianSize; }},
        {"contrast", "contrast", +[](P& p) -> std::string& { return p.contrast; }},
        {"registration", "registration", +[](P& p) -> std::string& { return p.registration; }},
        {"min_scale", "min_scale", +[](P& p) -> double& { return p.bounds.minScale; }},
        {"max_scale", "max_scale", +[](P& p) -> double& { return p.bounds.maxScale; }},
        {"max_anisotropy", "max_anisotropy",
         +[](P& p) -> double& { return p.bounds.maxAnisotropy; }},
        {"max_skew", "max_skew", +[](P& p) -> double& { return p.bounds.maxSkew; }},
        {"mirror", "mirror", +[](P& p) -> bool& { return p.considerMirror; }},
        {"accept_score", "accept_score", +[](P& p) -> double& { return p.acceptScore; }},
    };
    return fields;
}

const std::vector<SegmentationField>& segmentationFields() {
    using S = SegmentationParameters;
    static const std::vector<SegmentationField> fields{
        {"channel", "channel", +[](S& s) -> std::string& { return s.channel; }},
        {"invert", "invert", +[](S& s) -> bool& { return s.invert; }},
        {"disk_diameter", "disk", +[](S& s) -> int& { return s.diskDiameter; }},
        {"min_size", "min_size", +[](S& s) -> int& { return s.minSize; }},
        {"mark_value", "mark_value", +[](S& s) -> int& { return s.markValue; }},
    };
    return fields;
}

std::string processingJson(const ProcessingParameters& p) {
    nlohmann::json j = nlohmann::json::object();
    writeJson(processingFields(), p, j);
    if (p.zones) {
        j["zones"] = {{"table", p.zones->tableJson}};
    }
    if (p.segmentation) {
        auto& g = j["segmentation"] = nlohmann::json::object();
        writeJson(segmentationFields(), *p.segmentation, g);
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
    readJson(processingFields(), j, p);
    if (j.contains("zones") && j["zones"].is_object()) {
        p.zones = ZoneParameters{j["zones"].value("table", "")};
    }
    if (j.contains("segmentation") && j["segmentation"].is_object()) {
        const auto& g = j["segmentation"];
        SegmentationParameters s;
        readJson(segmentationFields(), g, s);
        if (g.contains("threshold") && g["threshold"].is_number_integer()) {
            s.threshold = g["threshold"].get<int>();
        }
        p.segmentation = s;
    }
    return p;
}

}  // namespace microvol::daemon
