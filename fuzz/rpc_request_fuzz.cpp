// Protobuf requests as gRPC hands them to the handlers: the bytes parsed as a RenderRequest and
// an ExportRequest (any field, any value), then converted and validated by the code the Render
// and Export handlers run before any work (render_parameters.h, export_parameters.h).
#include "daemon/rpc/export_parameters.h"
#include "daemon/rpc/render_parameters.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    microvol::v1::RenderRequest render;
    if (render.ParseFromArray(data, static_cast<int>(size))) {
        const microvol::pipeline::TissueLevels levels{60.0, 150.0, 220.0, 0.4};
        (void)microvol::daemon::renderParamsFrom(render.parameters());
        (void)microvol::daemon::renderParamsFrom(render.parameters(), levels);
    }
    microvol::v1::ExportRequest exportRequest;
    if (exportRequest.ParseFromArray(data, static_cast<int>(size))) {
        (void)microvol::daemon::exportJobFrom(exportRequest);
    }
    return 0;
}
