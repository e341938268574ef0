// `microvol export`: a volume file (offline) or a session's live volume (through microvold) as
// OME-TIFF, OME-Zarr (optionally live: growing while capture goes on), or a PLY/STL surface
// mesh in µm.

#include <unistd.h>

#include <chrono>
#include <fstream>
#include <memory>
#include <string>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "daemon/cli/offline/volume_input.h"
#include "daemon/cli/online/daemon_client.h"
#include "pipeline/export/export_format.h"
#include "pipeline/export/mesh.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::cli {

namespace {

constexpr std::string_view kName = "export";

struct ExportOptions {
    VolumeInputOptions volume;  // offline: the volume file or store
    std::int64_t session = 0;   // online: the session
    std::string output;
    std::string format;  // empty: from the output's name
    std::string source = "density";
    double level = 128;
    std::string inside = "below";
    int label = 0;
    int decimate = 1;         // mesh: level of detail
    bool allowLarge = false;  // mesh from a session: over the daemon's size limit
    int chunk = 256;          // OME-Zarr
    bool live = false;
    std::uint64_t untilSlices = 0;
};

Result<pipeline::ExportFormat> formatFor(const ExportOptions& o) {
    if (!o.format.empty()) {
        return pipeline::parseExportFormat(o.format);
    }
    const auto endsWith = [&](std::string_view suffix) {
        return o.output.size() >= suffix.size() &&
               o.output.compare(o.output.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    if (endsWith(".ply")) {
        return pipeline::ExportFormat::Ply;
    }
    if (endsWith(".stl")) {
        return pipeline::ExportFormat::Stl;
    }
    if (endsWith(".zarr") || endsWith(".zarr/")) {
        return pipeline::ExportFormat::OmeZarr;
    }
    if (endsWith(".tif") || endsWith(".tiff")) {
        return pipeline::ExportFormat::OmeTiff;
    }
    return fail(ErrorCode::InvalidArgument,
                "cannot tell the format from '{}'; give --format ome-tiff|ome-zarr|ply|stl",
                o.output);
}

Result<pipeline::MeshParams> meshParamsFor(const ExportOptions& o) {
    pipeline::MeshParams p;
    auto source = pipeline::parseMeshSource(o.source);
    if (!source) {
        return tl::unexpected(source.error());
    }
    auto inside = pipeline::parseMeshInside(o.inside);
    if (!inside) {
        return tl::unexpected(inside.error());
    }
    p.source = *source;
    p.inside = *inside;
    p.level = o.level;
    p.label = o.label;
    p.decimate = o.decimate;
    if (auto ok = pipeline::validate(p); !ok) {
        return tl::unexpected(ok.error());
    }
    return p;
}

int exportOffline(const ExportOptions& o, pipeline::ExportFormat format,
                  const pipeline::MeshParams& mesh) {
    auto input = readVolumeInput(o.volume);
    if (!input) {
        return reportError(kName, input.error());
    }
    const pipeline::Volume* volume = &input->volume;
    nlohmann::json result{{"output", o.output}, {"format", pipeline::exportFormatName(format)}};
    result.update(describeVolumeInput(*input));
    if (const auto meshFormat = pipeline::meshFormatOf(format)) {
        // On a terminal: the slabs of cubes done, with the time left at the rate so far.
        TerminalProgress progress("export");
        auto surface = pipeline::extractSurface(*volume, mesh, {}, progress.stage("mesh, slab"));
        progress.end();
        if (!surface) {
            return reportError(kName, surface.error());
        }
        if (auto ok = pipeline::writeMesh(o.output, *surface, *meshFormat); !ok) {
            return reportError(kName, ok.error());
        }
        result["vertices"] = surface->vertices.size();
        result["triangles"] = surface->triangles.size();
    } else if (format == pipeline::ExportFormat::OmeTiff) {
        if (auto ok = pipeline::writeOmeTiff(o.output, *volume); !ok) {
            return reportError(kName, ok.error());
        }
    } else {
        pipeline::OmeZarrOptions options;
        options.chunk = o.chunk;
        TerminalProgress progress("export");
        const auto ok =
            pipeline::writeOmeZarr(o.output, *volume, options, progress.stage("ome-zarr, slice"));
        progress.end();
        if (!ok) {
            return reportError(kName, ok.error());
        }
        result["slices"] = volume->depth();
    }
    fmt::print("{}\n", result.dump());
    return kExitOk;
}

// The daemon writes the store on its host (the socket is local, so that is this host), live
// until --until-slices or Ctrl-C.
int exportZarrOnline(const ExportOptions& o) {
    v1::ExportZarrRequest request;
    request.set_session_id(o.session);
    request.set_path(std::filesystem::absolute(o.output).lexically_normal().string());
    request.set_live(o.live);
    request.set_until_slices(o.untilSlices);
    request.set_chunk(o.chunk);
    // Live exports have no deadline: they end with --until-slices or when the user stops them.
    auto context = contextWithDeadline(std::chrono::seconds(o.live ? 0 : 600));
    auto reader = connect()->ExportZarr(context.get(), request);
    v1::ExportZarrProgress progress;
    v1::ExportZarrProgress last;
    const bool showProgress = ::isatty(STDERR_FILENO) != 0;
    while (reader->Read(&progress)) {
        last = progress;
        if (showProgress) {
            fmt::print(stderr, "\rmicrovol export: {} slices in {} (volume version {})",
                       progress.slices(), o.output, progress.volume_version());
        } else if (o.live) {
            fmt::print("{}\n", nlohmann::json{{"slices", progress.slices()},
                                              {"volume_version", progress.volume_version()},
                                              {"rewritten", progress.rewritten()},
                                              {"append_ms", progress.append_ms()},
                                              {"volume_level", progress.volume_level()}}
                                   .dump());
            std::fflush(stdout);
        }
    }
    if (showProgress) {
        fmt::print(stderr, "\n");
    }
    const grpc::Status status = reader->Finish();
    if (!status.ok()) {
        return reportStatus(kName, status);
    }
    fmt::print("{}\n", nlohmann::json{{"output", o.output},
                                      {"format", "ome-zarr"},
                                      {"slices", last.slices()},
                                      {"volume_version", last.volume_version()},
                                      {"volume_level", last.volume_level()}}
                           .dump());
    return kExitOk;
}

// Streams the daemon's export into a temporary file beside `o.output`, then moves it into place.
int exportOnline(const ExportOptions& o, pipeline::ExportFormat format,
                 const pipeline::MeshParams& mesh) {
    auto temp = pipeline::tempPathFor(o.output);
    if (!temp) {
        return reportError(kName, temp.error());
    }
    auto context = contextWithDeadline(std::chrono::seconds(600));
    v1::ExportRequest request;
    request.set_session_id(o.session);
    request.set_format(std::string(pipeline::exportFormatName(format)));
    request.mutable_mesh()->set_source(std::string(pipeline::meshSourceName(mesh.source)));
    request.mutable_mesh()->set_level(mesh.level);
    request.mutable_mesh()->set_inside(std::string(pipeline::meshInsideName(mesh.inside)));
    request.mutable_mesh()->set_label(mesh.label);
    request.mutable_mesh()->set_decimate(mesh.decimate);
    request.set_allow_large(o.allowLarge);
    auto reader = connect()->Export(context.get(), request);
    std::ofstream out(*temp, std::ios::binary);
    v1::ExportChunk chunk;
    std::uint64_t received = 0;
    std::uint64_t total = 0;
    std::uint64_t version = 0;
    int level = 0;
    const bool showProgress = ::isatty(STDERR_FILENO) != 0;
    // The daemon's progress while it makes a mesh, with the time left at the stage's rate so far.
    TerminalProgress making("export");
    while (reader->Read(&chunk)) {
        if (!chunk.stage().empty()) {
            making.update(chunk.stage() + " (microvold), slab", chunk.done(), chunk.total());
            continue;
        }
        making.end();
        out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
        received += chunk.data().size();
        total = chunk.total_bytes();
        version = chunk.volume_version();
        level = chunk.volume_level();
        if (showProgress) {
            fmt::print(stderr, "\rmicrovol export: {:.1f} of {:.1f} MiB",
                       double(received) / 1048576.0, double(total) / 1048576.0);
        }
    }
    making.end();
    if (showProgress && received > 0) {
        fmt::print(stderr, "\n");
    }
    out.close();
    const grpc::Status status = reader->Finish();
    std::error_code ec;
    if (!status.ok() || !out || received != total) {
        std::filesystem::remove(*temp, ec);
        if (status.ok()) {
            return reportError(kName,
                               Error(ErrorCode::DataLoss, fmt::format("{}: received {} of {} bytes",
                                                                      o.output, received, total)));
        }
        return reportStatus(kName, status);
    }
    if (auto ok = pipeline::commitFile(*temp, o.output); !ok) {
        std::filesystem::remove(*temp, ec);
        return reportError(kName, ok.error());
    }
    fmt::print("{}\n", nlohmann::json{{"output", o.output},
                                      {"format", pipeline::exportFormatName(format)},
                                      {"volume_version", version},
                                      {"volume_level", level},
                                      {"bytes", received}}
                           .dump());
    return kExitOk;
}

int runExport(const ExportOptions& o) {
    if (o.volume.path.empty() == (o.session == 0)) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        "give either a volume file or --session, not both"));
    }
    auto format = formatFor(o);
    if (!format) {
        return reportError(kName, format.error());
    }
    auto mesh = meshParamsFor(o);
    if (!mesh) {
        return reportError(kName, mesh.error());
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
        return exportOffline(o, *format, *mesh);
    }
    return *format == pipeline::ExportFormat::OmeZarr ? exportZarrOnline(o)
                                                      : exportOnline(o, *format, *mesh);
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
    sub->add_option("--source", o->source,
                    "Mesh: density (an iso-surface), labels (the nuclei) or zones")
        ->capture_default_str();
    sub->add_option("--iso", o->level, "Mesh: iso level, gray 0-255")->capture_default_str();
    sub->add_option("--inside", o->inside, "Mesh: which side of the level is inside, below|above")
        ->capture_default_str();
    sub->add_option("--label", o->label, "Mesh from labels or zones: only this label (0 = any)")
        ->capture_default_str();
    sub->add_option("--decimate", o->decimate,
                    "Mesh: level of detail, the volume reduced by this factor in x and y (1..16)")
        ->capture_default_str();
    sub->add_flag("--allow-large", o->allowLarge,
                  "Mesh from a session: make it even if larger than the daemon's limit "
                  "(mesh_max_mbytes)");
    return Command{sub, [o] { return runExport(*o); }};
}

}  // namespace microvol::cli
