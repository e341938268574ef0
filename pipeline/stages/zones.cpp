#include "pipeline/stages/zones.h"

#include <array>
#include <cmath>
#include <set>

#include <nlohmann/json.hpp>

#include "pipeline/core/json_nesting.h"
#include "pipeline/io/image.h"

namespace microvol::pipeline {

namespace {

struct PresetRow {
    int label;
    int low;
    int high;
};

constexpr std::array<PresetRow, 4> kTable1{
    {{2, 0, 63}, {1, 64, 127}, {4, 128, 191}, {3, 192, 255}}};
constexpr std::array<PresetRow, 4> kTable3{
    {{1, 0, 50}, {2, 51, 100}, {3, 101, 150}, {4, 151, 200}}};

// Maps every pixel; returns the first non-zero label without a zone (lowOf < 0), or 0.
template <typename T, typename L>
int mapRows(const cv::Mat& gray, const cv::Mat& labels, const std::vector<int>& lowOf,
            const std::vector<double>& scaleOf, cv::Mat& out) {
    for (int y = 0; y < gray.rows; ++y) {
        const T* in = gray.ptr<T>(y);
        const L* label = labels.ptr<L>(y);
        T* dst = out.ptr<T>(y);
        for (int x = 0; x < gray.cols; ++x) {
            const std::size_t l = label[x];
            if (l == 0) {
                dst[x] = in[x];
                continue;
            }
            if (lowOf[l] < 0) {
                return static_cast<int>(l);
            }
            dst[x] = static_cast<T>(lowOf[l] + static_cast<int>(std::lround(in[x] * scaleOf[l])));
        }
    }
    return 0;
}

template <typename T>
int mapRows(const cv::Mat& gray, const cv::Mat& labels, const std::vector<int>& lowOf,
            const std::vector<double>& scaleOf, cv::Mat& out) {
    return labels.depth() == CV_16U ? mapRows<T, std::uint16_t>(gray, labels, lowOf, scaleOf, out)
                                    : mapRows<T, std::uint8_t>(gray, labels, lowOf, scaleOf, out);
}

}  // namespace

const Zone* ZoneTable::findLabel(int label) const {
    for (const auto& zone : zones) {
        if (zone.label == label) {
            return &zone;
        }
    }
    return nullptr;
}

const Zone* ZoneTable::findName(std::string_view name) const {
    for (const auto& zone : zones) {
        if (zone.name == name) {
            return &zone;
        }
    }
    return nullptr;
}

Result<ZoneTable> zonePreset(std::string_view name, int containerBits) {
    const PresetRow* rows = nullptr;
    if (name == "table1") {
        rows = kTable1.data();
    } else if (name == "table3") {
        rows = kTable3.data();
    } else {
        return fail(ErrorCode::InvalidArgument,
                    "zones: preset '{}' is unknown (valid: table1, table3)", name);
    }
    if (containerBits != 8 && containerBits != 16) {
        return fail(ErrorCode::InvalidArgument, "zones: preset depth must be 8 or 16 bits, got {}",
                    containerBits);
    }
    const int factor = containerBits == 16 ? 257 : 1;
    ZoneTable table;
    for (std::size_t i = 0; i < 4; ++i) {
        table.zones.push_back(Zone{rows[i].label, "region" + std::to_string(rows[i].label),
                                   rows[i].low * factor, rows[i].high * factor});
    }
    return table;
}

Result<ZoneTable> parseZoneTable(std::string_view text) {
    if (auto ok = checkJsonNesting(text, "zone table"); !ok) {
        return tl::unexpected(ok.error());
    }
    try {
        const auto json = nlohmann::json::parse(text);
        if (!json.is_object() || !json.contains("zones") || !json["zones"].is_array()) {
            return fail(ErrorCode::InvalidArgument,
                        "zone table: expected an object with a "
                        "\"zones\" array");
        }
        ZoneTable table;
        std::size_t index = 0;
        for (const auto& entry : json["zones"]) {
            if (!entry.is_object()) {
                return fail(ErrorCode::InvalidArgument, "zone table: zone #{} must be an object",
                            index);
            }
            if (entry.contains("name") && !entry["name"].is_string()) {
                return fail(ErrorCode::InvalidArgument,
                            "zone table: zone #{}: \"name\" must be a string", index);
            }
            for (const char* key : {"label", "low", "high"}) {
                if (!entry.contains(key) || !entry[key].is_number_integer()) {
                    return fail(ErrorCode::InvalidArgument,
                                "zone table: zone #{}: \"{}\" must be an integer", index, key);
                }
            }
            Zone zone;
            zone.label = entry["label"].get<int>();
            zone.low = entry["low"].get<int>();
            zone.high = entry["high"].get<int>();
            zone.name = entry.value("name", "region" + std::to_string(zone.label));
            table.zones.push_back(std::move(zone));
            ++index;
        }
        return table;
    } catch (const nlohmann::json::exception& e) {
        return fail(ErrorCode::InvalidArgument, "zone table: malformed JSON: {}", e.what());
    }
}

Status validate(const ZoneTable& table, int maxValue) {
    if (table.zones.empty()) {
        return fail(ErrorCode::InvalidArgument, "zone table: no zones");
    }
    std::set<int> labels;
    std::set<std::string> names;
    for (const auto& zone : table.zones) {
        if (zone.label < 1 || zone.label > 65535) {
            return fail(ErrorCode::InvalidArgument, "zone {}: label must be within 1..65535",
                        zone.label);
        }
        if (!labels.insert(zone.label).second) {
            return fail(ErrorCode::InvalidArgument, "zone {}: label appears twice", zone.label);
        }
        if (zone.name.empty() || !names.insert(zone.name).second) {
            return fail(ErrorCode::InvalidArgument, "zone {}: name '{}' is empty or not unique",
                        zone.label, zone.name);
        }
        if (zone.low < 0 || zone.low > zone.high || zone.high > maxValue) {
            return fail(ErrorCode::InvalidArgument,
                        "zone {} ('{}'): range must satisfy 0 <= low <= high <= {}, got {}-{}",
                        zone.label, zone.name, maxValue, zone.low, zone.high);
        }
    }
    return {};
}

Result<cv::Mat> mapZones(const cv::Mat& image, const cv::Mat& labels, const ZoneTable& table) {
    if (auto ok = checkImage(image, "zones"); !ok) {
        return tl::unexpected(ok.error());
    }
    const cv::Mat gray = grayOf(image);
    const int maxValue = static_cast<int>(maxValueOf(gray));
    if (auto ok = validate(table, maxValue); !ok) {
        return tl::unexpected(ok.error());
    }
    if (labels.empty() || labels.channels() != 1 ||
        (labels.depth() != CV_8U && labels.depth() != CV_16U)) {
        return fail(ErrorCode::InvalidArgument,
                    "zones: label image must be 8- or 16-bit single-channel");
    }
    if (labels.size() != gray.size()) {
        return fail(ErrorCode::InvalidArgument,
                    "zones: label image is {}x{} but the slice is {}x{}", labels.cols, labels.rows,
                    gray.cols, gray.rows);
    }
    // Per-label offset and slope, indexed by label value; -1 marks labels without a zone.
    const std::size_t labelCount = labels.depth() == CV_16U ? 65536 : 256;
    std::vector<int> lowOf(labelCount, -1);
    std::vector<double> scaleOf(labelCount, 0.0);
    for (const auto& zone : table.zones) {
        if (static_cast<std::size_t>(zone.label) < labelCount) {
            lowOf[static_cast<std::size_t>(zone.label)] = zone.low;
            scaleOf[static_cast<std::size_t>(zone.label)] =
                static_cast<double>(zone.high - zone.low) / maxValue;
        }
    }
    cv::Mat out(gray.size(), gray.type());
    const int missing = gray.depth() == CV_16U
                            ? mapRows<std::uint16_t>(gray, labels, lowOf, scaleOf, out)
                            : mapRows<std::uint8_t>(gray, labels, lowOf, scaleOf, out);
    if (missing != 0) {
        return fail(ErrorCode::InvalidArgument,
                    "zones: region {} of the label image has no zone in the table", missing);
    }
    return out;
}

Result<ZoneTable> zoneTableOrTable1(std::string_view json, int containerBits) {
    return json.empty() ? zonePreset("table1", containerBits) : parseZoneTable(json);
}

Result<cv::Mat> zoneChannel(const cv::Mat& labels) {
    if (labels.type() == CV_8UC1) {
        return labels;
    }
    if (labels.type() != CV_16UC1) {
        return fail(ErrorCode::InvalidArgument, "zones: labels must be 8- or 16-bit, got type {}",
                    labels.type());
    }
    double highest = 0;
    cv::minMaxLoc(labels, nullptr, &highest);
    if (highest > 255) {
        return fail(ErrorCode::InvalidArgument,
                    "zone label {}: a volume's zones channel holds labels 1..255", highest);
    }
    cv::Mat out;
    labels.convertTo(out, CV_8UC1);
    return out;
}

}  // namespace microvol::pipeline
