#include "daemon/rpc/export_parameters.h"

namespace microvol::daemon {

Result<ExportJob> exportJobFrom(const v1::ExportRequest& request) {
    ExportJob job;
    if (!request.format().empty()) {
        auto format = pipeline::parseExportFormat(request.format());
        if (!format) {
            return tl::unexpected(format.error());
        }
        job.format = *format;
    }
    if (job.format == pipeline::ExportFormat::OmeZarr) {
        return fail(ErrorCode::InvalidArgument,
                    "export: ome-zarr is not streamed; use ExportZarr, which writes it on the "
                    "daemon's host");
    }
    const v1::MeshParameters& m = request.mesh();
    if (!m.source().empty()) {
        auto source = pipeline::parseMeshSource(m.source());
        if (!source) {
            return tl::unexpected(source.error());
        }
        job.mesh.source = *source;
    }
    if (m.has_level()) {
        job.mesh.level = m.level();
    }
    if (!m.inside().empty()) {
        auto inside = pipeline::parseMeshInside(m.inside());
        if (!inside) {
            return tl::unexpected(inside.error());
        }
        job.mesh.inside = *inside;
    }
    job.mesh.label = m.label();
    job.mesh.decimate = m.decimate() == 0 ? 1 : m.decimate();
    job.allowLarge = request.allow_large();
    if (auto ok = pipeline::validate(job.mesh); !ok) {
        return tl::unexpected(ok.error());
    }
    return job;
}

}  // namespace microvol::daemon
