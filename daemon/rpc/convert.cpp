#include "daemon/rpc/convert.h"

namespace microvol::daemon {

void toProto(const SliceRecord& r, v1::Slice* out) {
    out->set_id(r.id);
    out->set_session_id(r.session);
    out->set_index(r.metadata.index);
    out->set_thickness_um(r.metadata.thicknessUm);
    out->set_pixel_size_um(r.metadata.pixelSizeUm);
    out->set_capture_time_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 r.metadata.captureTime.time_since_epoch())
                                 .count());
    out->set_camera(r.metadata.cameraId);
    out->set_exposure_us(r.metadata.exposureUs);
    out->set_gain_db(r.metadata.gainDb);
    out->set_bit_depth(r.metadata.bitDepth);
    out->set_sequence(r.metadata.sequence);
    out->set_status(r.status);
    out->set_file(r.file.string());
    out->set_notes(r.notes);
    out->set_excluded(r.excluded);
}

grpc::ServerUnaryReactor* finishWith(grpc::CallbackServerContext* context,
                                     const grpc::Status& status) {
    auto* reactor = context->DefaultReactor();
    reactor->Finish(status);
    return reactor;
}

}  // namespace microvol::daemon
