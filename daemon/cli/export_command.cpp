// `microvol export`: a volume file converted here (offline/export_file.h) or a session's live
// volume exported by microvold (online/live_export.h), as OME-TIFF, OME-Zarr (from a session
// optionally live: growing while capture goes on), or a PLY/STL surface mesh in µm. The mesh
// options are declared from the mesh parameter table (daemon/volume_parameters/mesh_fields.h), so
// both ways take the same names, help and defaults.

#include <filesystem>
#include <memory>
#include <string>

#include "daemon/api/parameter_table.h"
#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/offline/export_file.h"
#include "daemon/cli/online/live_export.h"
#include "daemon/cli/tables/parameter_options.h"
#include "daemon/volume_parameters/mesh_fields.h"
#include "pipeline/export/export_format.h"

namespace microvol::cli {

namespace {

constexpr std::string_view kName = "export";

struct ExportOptions {
    VolumeInputOptions volume;  // offline: the volume file or store
    std::int64_t session = 0;   // online: the session
    std::string output;
    std::string format;         // empty: from the output's name
    pipeline::MeshParams mesh;  // the mesh table's fields
    ParameterTexts meshTexts;   // its choices, as typed
    bool allowLarge = false;    // mesh from a session: over the daemon's size limit
    int chunk = 256;            // OME-Zarr
    bool live = false;
    std::uint64_t untilSlices = 0;
};

Result<pipeline::ExportFormat> formatFor(const ExportOptions& o) {
    if (!o.format.empty()) {
        return pipeline::parseExportFormat(o.format);
    }
    if (const auto named = pipeline::exportFormatOfName(o.output)) {
        return *named;
    }
    return fail(ErrorCode::InvalidArgument,
                "cannot tell the format from '{}'; give --format ome-tiff|ome-zarr|ply|stl",
                o.output);
}

int runExport(ExportOptions& o, const CLI::App& command) {
    if (o.volume.path.empty() == (o.session == 0)) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        "give either a volume file or --session, not both"));
    }
    auto format = formatFor(o);
    if (!format) {
        return reportError(kName, format.error());
    }
    if (auto ok = readParameterTexts(api::meshFields(), o.meshTexts, o.mesh); !ok) {
        return reportError(kName, ok.error());
    }
    if (auto ok = pipeline::validate(o.mesh); !ok) {
        return reportError(kName, ok.error());
    }
    if (o.session != 0 && (o.volume.level >= 0 || o.volume.maxMemoryMbytes > 0)) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        "--level and --max-memory are for a volume file or store; "
                                        "a session's export is at its volume's own level"));
    }
    if (o.live && (!o.volume.path.empty() || *format != pipeline::ExportFormat::OmeZarr)) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        "--live needs --session and the ome-zarr format"));
    }
    if (!o.volume.path.empty()) {
        return exportVolumeFile(FileExport{.input = o.volume,
                                           .output = o.output,
                                           .format = *format,
                                           .mesh = o.mesh,
                                           .chunk = o.chunk});
    }
    if (*format == pipeline::ExportFormat::OmeZarr) {
        v1::ExportZarrRequest request;
        request.set_session_id(o.session);
        request.set_path(std::filesystem::absolute(o.output).lexically_normal().string());
        request.set_live(o.live);
        request.set_until_slices(o.untilSlices);
        request.set_chunk(o.chunk);
        return exportZarrThroughDaemon(request, o.output);
    }
    v1::ExportRequest request;
    request.set_session_id(o.session);
    request.set_format(std::string(pipeline::exportFormatName(*format)));
    // Only what was given: the daemon's defaults are MeshParams' own.
    api::toApi(givenFields(api::meshFields(), command), o.mesh, request.mutable_mesh());
    request.set_allow_large(o.allowLarge);
    return exportThroughDaemon(request, o.output);
}

}  // namespace

Command addExportCommand(CLI::App& app) {
    auto o = std::make_shared<ExportOptions>();
    CLI::App* sub = app.add_subcommand(
        "export", "Save a volume file or a session's live volume as OME-TIFF or a surface mesh");
    sub->add_option("volume", o->volume.path,
                    "Volume file (.ome.tif) or OME-Zarr store (.zarr) to convert offline");
    addVolumeInputOptions(*sub, o->volume);
    sub->add_option("--session", o->session, "Session whose live volume microvold exports");
    sub->add_option("-o,--output", o->output, "Output (.ome.tif, .ome.zarr, .ply, .stl)")
        ->check(outputPath())
        ->required();
    sub->add_option("--format", o->format,
                    "ome-tiff|ome-zarr|ply|stl (default: from the output's name)");
    sub->add_option("--chunk", o->chunk, "OME-Zarr: chunk side in x and y")->capture_default_str();
    sub->add_flag("--live", o->live,
                  "OME-Zarr from a session: keep appending slices as they join the volume");
    sub->add_option("--until-slices", o->untilSlices,
                    "With --live: finish once the store holds this many slices");
    addParameterOptions(*sub, api::meshFields(), o->mesh, o->meshTexts);
    sub->add_flag("--allow-large", o->allowLarge,
                  "Mesh from a session: make it even if larger than the daemon's limit "
                  "(mesh_max_mbytes)");
    return Command{sub, [o, sub] { return runExport(*o, *sub); }};
}

}  // namespace microvol::cli
