#include "daemon/rpc/export_parameters.h"

#include "daemon/api/parameter_table.h"
#include "daemon/volume_parameters/mesh_fields.h"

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
    if (auto fields = api::fromApi(api::meshFields(), request.mesh(), job.mesh); !fields) {
        return tl::unexpected(fields.error());
    }
    job.allowLarge = request.allow_large();
    if (auto ok = pipeline::validate(job.mesh); !ok) {
        return tl::unexpected(ok.error());
    }
    return job;
}

}  // namespace microvol::daemon
