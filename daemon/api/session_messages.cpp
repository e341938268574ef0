#include "daemon/api/session_messages.h"

#include "daemon/api/parameter_table.h"

namespace microvol::daemon {

Result<ProcessingParameters> processingFrom(const v1::ProcessingParameters& message) {
    ProcessingParameters out;
    if (auto read = api::fromApi(processingFields(), message, out); !read) {
        return tl::unexpected(read.error().withContext("session parameters"));
    }
    if (message.has_zones()) {
        out.zones = ZoneParameters{message.zones().table_json()};
    }
    if (message.has_segmentation()) {
        auto segmentation = segmentationFrom(message.segmentation());
        if (!segmentation) {
            return tl::unexpected(segmentation.error());
        }
        out.segmentation = *segmentation;
    }
    return out;
}

Result<SegmentationParameters> segmentationFrom(const v1::SegmentationParameters& message) {
    SegmentationParameters s;
    if (auto read = api::fromApi(segmentationFields(), message, s); !read) {
        return tl::unexpected(read.error().withContext("segmentation"));
    }
    if (message.has_threshold()) {
        s.threshold = message.threshold();
    }
    return s;
}

void toProto(const ProcessingParameters& p, v1::ProcessingParameters* out) {
    api::toApi(api::allOf(processingFields()), p, out);
    if (p.zones) {
        out->mutable_zones()->set_table_json(p.zones->tableJson);
    }
    if (p.segmentation) {
        auto* segmentation = out->mutable_segmentation();
        api::toApi(api::allOf(segmentationFields()), *p.segmentation, segmentation);
        if (p.segmentation->threshold) {
            segmentation->set_threshold(*p.segmentation->threshold);
        }
    }
}

Result<CameraSettings> cameraSettingsFrom(const v1::CameraSettings& message) {
    CameraSettings settings;
    if (auto read = api::fromApi(cameraSettingsFields(), message, settings); !read) {
        return tl::unexpected(read.error());
    }
    return settings;
}

void toProto(const CameraSettings& settings, v1::CameraSettings* out) {
    api::toApi(api::allOf(cameraSettingsFields()), settings, out);
}

}  // namespace microvol::daemon
