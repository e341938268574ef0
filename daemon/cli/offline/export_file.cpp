#include "daemon/cli/offline/export_file.h"

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr.h"

namespace microvol::cli {

namespace {

constexpr std::string_view kName = "export";

// A volume file to OME-TIFF or OME-Zarr, a section at a time: the volume is never held whole,
// so one larger than memory converts at full resolution.
int exportSectionBySection(const FileExport& job) {
    auto input = openVolumeSections(job.input);
    if (!input) {
        return reportError(kName, input.error());
    }
    const pipeline::OmeTiffShape& shape = input->shape;
    const int depth = static_cast<int>(shape.thicknessesUm.size());
    nlohmann::json result{{"output", job.output},
                          {"format", pipeline::exportFormatName(job.format)}};
    result.update(describeVolumeSections(*input));
    // On a terminal: the sections written, with the time left at the rate so far.
    TerminalProgress progress("export");
    const auto section = [&](int z) -> Result<pipeline::OmeTiffSection> {
        auto read = input->section(z);
        progress.update("section", static_cast<std::uint64_t>(z + 1),
                        static_cast<std::uint64_t>(depth));
        return read;
    };
    Status written;
    if (job.format == pipeline::ExportFormat::OmeTiff) {
        written = pipeline::writeOmeTiff(job.output, shape, section);
    } else {  // the store keeps no colours (ome_zarr.h)
        const pipeline::ZarrVolumeShape zarr{shape.width,      shape.height,     shape.bits,
                                             shape.spacingXUm, shape.spacingYUm, depth,
                                             shape.labels};
        pipeline::OmeZarrOptions options;
        options.chunk = job.chunk;
        written = pipeline::writeOmeZarr(
            job.output, zarr,
            [&](int z) -> Result<pipeline::ZarrSection> {
                auto read = section(z);
                if (!read) {
                    return tl::unexpected(read.error());
                }
                return pipeline::ZarrSection{std::move(read->density),
                                             shape.thicknessesUm[static_cast<std::size_t>(z)],
                                             std::move(read->labels)};
            },
            options);
        result["slices"] = depth;
    }
    progress.end();
    if (!written) {
        return reportError(kName, written.error());
    }
    fmt::print("{}\n", result.dump());
    return kExitOk;
}

}  // namespace

int exportVolumeFile(const FileExport& job) {
    const auto meshFormat = pipeline::meshFormatOf(job.format);
    if (!meshFormat) {
        return exportSectionBySection(job);
    }
    // A mesh is extracted from the volume whole (at the level a store's budget holds).
    auto input = readVolumeInput(job.input);
    if (!input) {
        return reportError(kName, input.error());
    }
    nlohmann::json result{{"output", job.output},
                          {"format", pipeline::exportFormatName(job.format)}};
    result.update(describeVolumeInput(*input));
    // On a terminal: the slabs of cubes done, with the time left at the rate so far.
    TerminalProgress progress("export");
    auto surface =
        pipeline::extractSurface(input->volume, job.mesh, {}, progress.stage("mesh, slab"));
    progress.end();
    if (!surface) {
        return reportError(kName, surface.error());
    }
    if (auto ok = pipeline::writeMesh(job.output, *surface, *meshFormat); !ok) {
        return reportError(kName, ok.error());
    }
    result["vertices"] = surface->vertices.size();
    result["triangles"] = surface->triangles.size();
    fmt::print("{}\n", result.dump());
    return kExitOk;
}

}  // namespace microvol::cli
