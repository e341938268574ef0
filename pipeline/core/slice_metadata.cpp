#include "pipeline/core/slice_metadata.h"

#include <cmath>

namespace microvol {

bool isMetadataSource(const std::string& source) {
    return source == "request" || source == "camera" || source == "session" || source == "edit" ||
           source == "unknown";
}

Status validate(const SliceMetadata& m) {
    if (m.index < 0) {
        return fail(ErrorCode::InvalidArgument, "slice {}: index must be >= 0", m.index);
    }
    if (!std::isfinite(m.thicknessUm) || m.thicknessUm <= 0.0) {
        return fail(ErrorCode::InvalidArgument, "slice {}: thickness must be > 0 µm, got {}",
                    m.index, m.thicknessUm);
    }
    if (m.thicknessUm > kMaxThicknessUm) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: thickness must be <= {} µm, got {} (a unit mistake?)", m.index,
                    kMaxThicknessUm, m.thicknessUm);
    }
    if (!std::isfinite(m.pixelSizeUm) || m.pixelSizeUm <= 0.0) {
        return fail(ErrorCode::InvalidArgument, "slice {}: pixel size must be > 0 µm, got {}",
                    m.index, m.pixelSizeUm);
    }
    if (!std::isfinite(m.exposureUs) || m.exposureUs < 0.0) {
        return fail(ErrorCode::InvalidArgument, "slice {}: exposure must be >= 0 µs, got {}",
                    m.index, m.exposureUs);
    }
    if (!std::isfinite(m.gainDb)) {
        return fail(ErrorCode::InvalidArgument, "slice {}: gain must be finite, got {}", m.index,
                    m.gainDb);
    }
    if (m.bitDepth < 1 || m.bitDepth > 16) {
        return fail(ErrorCode::InvalidArgument, "slice {}: bit depth must be within 1..16, got {}",
                    m.index, m.bitDepth);
    }
    for (const auto& [what, source] : {std::pair{"thickness", &m.thicknessSource},
                                       std::pair{"pixel size", &m.pixelSizeSource}}) {
        if (!isMetadataSource(*source)) {
            return fail(ErrorCode::InvalidArgument,
                        "slice {}: {} source '{}' is unknown (valid: request, camera, session, "
                        "edit, unknown)",
                        m.index, what, *source);
        }
    }
    return {};
}

}  // namespace microvol
