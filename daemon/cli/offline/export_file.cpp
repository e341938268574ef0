#include "daemon/cli/offline/export_file.h"

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr.h"

namespace microvol::cli {

int exportVolumeFile(const FileExport& job) {
    constexpr std::string_view kName = "export";
    auto input = readVolumeInput(job.input);
    if (!input) {
        return reportError(kName, input.error());
    }
    const pipeline::Volume& volume = input->volume;
    nlohmann::json result{{"output", job.output},
                          {"format", pipeline::exportFormatName(job.format)}};
    result.update(describeVolumeInput(*input));
    if (const auto meshFormat = pipeline::meshFormatOf(job.format)) {
        // On a terminal: the slabs of cubes done, with the time left at the rate so far.
        TerminalProgress progress("export");
        auto surface = pipeline::extractSurface(volume, job.mesh, {}, progress.stage("mesh, slab"));
        progress.end();
        if (!surface) {
            return reportError(kName, surface.error());
        }
        if (auto ok = pipeline::writeMesh(job.output, *surface, *meshFormat); !ok) {
            return reportError(kName, ok.error());
        }
        result["vertices"] = surface->vertices.size();
        result["triangles"] = surface->triangles.size();
    } else if (job.format == pipeline::ExportFormat::OmeTiff) {
        if (auto ok = pipeline::writeOmeTiff(job.output, volume); !ok) {
            return reportError(kName, ok.error());
        }
    } else {
        pipeline::OmeZarrOptions options;
        options.chunk = job.chunk;
        TerminalProgress progress("export");
        const auto ok =
            pipeline::writeOmeZarr(job.output, volume, options, progress.stage("ome-zarr, slice"));
        progress.end();
        if (!ok) {
            return reportError(kName, ok.error());
        }
        result["slices"] = volume.depth();
    }
    fmt::print("{}\n", result.dump());
    return kExitOk;
}

}  // namespace microvol::cli
