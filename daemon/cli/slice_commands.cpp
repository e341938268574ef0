// Online commands about single slices of a session: `slice show|update|reorder|zones|
// registration|transform|blink`, `preview` (segmentation with given parameters, not stored) and
// `import` (existing image files as the session's next slices).

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/api/parameter_table.h"
#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/online/daemon_client.h"
#include "daemon/cli/tables/processing_options.h"
#include "daemon/parameters/processing_parameters.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/io/whole_slide.h"

namespace microvol::cli {

namespace {

// Writes bytes the daemon sent (atomically: a reader never sees half a file).
Status writeBytes(const std::string& path, const std::string& bytes) {
    return pipeline::writeTextFile(path, bytes);
}

// What `import` uploads for one file: its bytes as they are, or for a whole slide (a file of
// gigabytes) its section read here at the session's pixel size, as PNG — the pixels the daemon
// would read from the slide itself — named with what it was read from.
struct Upload {
    std::string bytes;
    std::string name;
};
Result<Upload> importBytes(v1::Microvol::Stub& stub, std::int64_t sessionId,
                           const std::string& file) {
    const std::string name = std::filesystem::path(file).filename().string();
    if (!pipeline::isWholeSlide(file)) {
        auto bytes = readInputFile(file);
        if (!bytes) {
            return tl::unexpected(bytes.error());
        }
        return Upload{std::move(*bytes), name};
    }
    v1::GetSessionRequest get;
    get.set_id(sessionId);
    v1::Session session;
    auto context = contextWithDeadline(std::chrono::seconds(30));
    if (const auto status = stub.GetSession(context.get(), get, &session); !status.ok()) {
        return fail(status.error_code() == grpc::StatusCode::NOT_FOUND ? ErrorCode::NotFound
                                                                       : ErrorCode::Unavailable,
                    "session {}: {}", sessionId, status.error_message());
    }
    auto section = pipeline::readSection(file, 0, session.pixel_size_um());
    if (!section) {
        return tl::unexpected(section.error());
    }
    auto png = pipeline::encodePng(section->image);
    if (!png) {
        return tl::unexpected(png.error());
    }
    return Upload{std::move(*png), name + " (" + section->origin + ")"};
}

nlohmann::json registrationJson(const v1::Registration& r) {
    return {{"index", r.index()},
            {"provenance", r.provenance()},
            {"score", r.score()},
            {"needs_review", r.needs_review()},
            {"transform", nlohmann::json::parse(r.transform_json(), nullptr, false)}};
}

struct SliceTarget {
    std::int64_t session = 0;
    int index = 0;
};

void addTarget(CLI::App* command, SliceTarget& target) {
    command->add_option("--session", target.session, "Session id")->required();
    command->add_option("--index", target.index, "Slice index")->required();
}

}  // namespace

Command addSliceCommand(CLI::App& app) {
    CLI::App* sub = app.add_subcommand("slice", "Look at or correct one slice of a session");
    sub->require_subcommand(1);
    struct Options {
        SliceTarget target;
        std::string rawOut;
        std::string processedOut;
        std::optional<double> thickness;
        std::optional<std::string> notes;
        bool exclude = false;
        bool include = false;
        std::vector<std::int64_t> ids;
        std::string geojson;
        std::string labels;
        std::string table;
        std::string output;
        std::string labelsOut;
        bool store = false;
        std::string matrix;
        double nudgeRotate = 0;
        double nudgeTx = 0;
        double nudgeTy = 0;
        std::string mode = "blend";
        double opacity = 0.5;
    };
    auto o = std::make_shared<Options>();
    CLI::App* show = sub->add_subcommand("show", "Print a slice; optionally save its images");
    addTarget(show, o->target);
    show->add_option("--raw-out", o->rawOut, "Save the raw pixels as captured (.tif)")
        ->check(outputPath());
    show->add_option("--processed-out", o->processedOut, "Save the processed slice (.png)")
        ->check(outputPath());
    CLI::App* update = sub->add_subcommand("update", "Correct thickness or notes, exclude");
    addTarget(update, o->target);
    update->add_option("--thickness", o->thickness, "µm (rebuilds the volume)");
    update->add_option("--notes", o->notes);
    update->add_flag("--exclude", o->exclude, "Leave the slice out of the volume");
    update->add_flag("--include", o->include, "Take an excluded slice back");
    CLI::App* reorder = sub->add_subcommand("reorder", "Put the session's slices in a new order");
    reorder->add_option("--session", o->target.session, "Session id")->required();
    reorder->add_option("--ids", o->ids, "Every slice id, in the new order")
        ->required()
        ->delimiter(',');
    CLI::App* zones = sub->add_subcommand("zones", "Map tissue zones of a slice (not stored)");
    addTarget(zones, o->target);
    zones->add_option("--geojson", o->geojson, "QuPath GeoJSON export of the outlines");
    zones->add_option("--labels", o->labels, "Label image (PNG) instead of GeoJSON");
    zones->add_option("--table", o->table, "Zone table JSON (default: the paper's Table 1)");
    zones->add_option("-o,--output", o->output, "Zoned slice (.png)")
        ->check(outputPath())
        ->required();
    zones->add_option("--labels-out", o->labelsOut, "Also save the label image")
        ->check(outputPath());
    zones->add_flag("--store", o->store, "Keep the outlines with the slice in the catalog");
    CLI::App* registration =
        sub->add_subcommand("registration", "Print a slice's transform to its neighbour");
    addTarget(registration, o->target);
    CLI::App* transform = sub->add_subcommand(
        "transform", "Replace a slice's transform with an expert's (rebuilds the volume)");
    addTarget(transform, o->target);
    transform->add_option("--matrix", o->matrix,
                          "Transform JSON, e.g. '{\"matrix\": [[1,0,5],[0,1,-3]]}'");
    transform->add_option("--nudge-rotate", o->nudgeRotate, "degrees added to the current one");
    transform->add_option("--nudge-tx", o->nudgeTx, "px added");
    transform->add_option("--nudge-ty", o->nudgeTy, "px added");
    CLI::App* blink = sub->add_subcommand("blink", "Blink comparator image: slice over neighbour");
    addTarget(blink, o->target);
    blink->add_option("--mode", o->mode, "blend|checkerboard|difference")->capture_default_str();
    blink->add_option("--opacity", o->opacity, "blend: opacity of the slice")
        ->capture_default_str();
    blink->add_option("-o,--output", o->output, "Blink image (.png)")
        ->check(outputPath())
        ->required();
    return Command{
        sub, [=]() -> int {
            auto stub = connect();
            auto context = contextWithDeadline(std::chrono::seconds(120));
            if (show->parsed()) {
                for (const auto& [path, kind] :
                     {std::pair{o->rawOut, v1::GetSliceRequest::RAW},
                      std::pair{o->processedOut, v1::GetSliceRequest::PROCESSED},
                      std::pair{std::string(), v1::GetSliceRequest::NONE}}) {
                    if (path.empty() && kind != v1::GetSliceRequest::NONE) {
                        continue;
                    }
                    v1::GetSliceRequest request;
                    request.set_session_id(o->target.session);
                    request.set_index(o->target.index);
                    request.set_image(kind);
                    v1::SliceImage image;
                    auto c = contextWithDeadline(std::chrono::seconds(120));
                    const auto status = stub->GetSlice(c.get(), request, &image);
                    if (!status.ok()) {
                        return reportStatus("slice show", status);
                    }
                    if (!path.empty()) {
                        if (auto ok = writeBytes(path, image.image()); !ok) {
                            return reportError("slice show", ok.error());
                        }
                    } else {
                        fmt::print("{}\n", sliceJson(image.slice()).dump());
                    }
                }
                return kExitOk;
            }
            if (update->parsed()) {
                if (o->exclude && o->include) {
                    return reportError(
                        "slice update",
                        Error(ErrorCode::InvalidArgument, "give --exclude or --include, not both"));
                }
                v1::UpdateSliceRequest request;
                request.set_session_id(o->target.session);
                request.set_index(o->target.index);
                if (o->thickness) {
                    request.set_thickness_um(*o->thickness);
                }
                if (o->notes) {
                    request.set_notes(*o->notes);
                }
                if (o->exclude || o->include) {
                    request.set_excluded(o->exclude);
                }
                v1::Slice slice;
                const auto status = stub->UpdateSlice(context.get(), request, &slice);
                if (!status.ok()) {
                    return reportStatus("slice update", status);
                }
                fmt::print("{}\n", sliceJson(slice).dump());
                return kExitOk;
            }
            if (reorder->parsed()) {
                v1::ReorderSlicesRequest request;
                request.set_session_id(o->target.session);
                for (const auto id : o->ids) {
                    request.add_slice_ids(id);
                }
                v1::ListSlicesResponse slices;
                const auto status = stub->ReorderSlices(context.get(), request, &slices);
                if (!status.ok()) {
                    return reportStatus("slice reorder", status);
                }
                for (const auto& s : slices.slices()) {
                    fmt::print("{}\n", sliceJson(s).dump());
                }
                return kExitOk;
            }
            if (zones->parsed()) {
                if (!o->geojson.empty() && !o->labels.empty()) {
                    return reportError("slice zones",
                                       Error(ErrorCode::InvalidArgument,
                                             "give at most one of --geojson and --labels (none: "
                                             "the outlines stored with the slice)"));
                }
                v1::MapZonesRequest request;
                request.set_session_id(o->target.session);
                request.set_index(o->target.index);
                request.set_store(o->store);
                if (!o->geojson.empty() || !o->labels.empty()) {
                    auto regions = readInputFile(o->geojson.empty() ? o->labels : o->geojson);
                    if (!regions) {
                        return reportError("slice zones", regions.error());
                    }
                    if (o->geojson.empty()) {
                        request.set_labels_png(*regions);
                    } else {
                        request.set_geojson(*regions);
                    }
                }
                if (!o->table.empty()) {
                    auto table = readInputFile(o->table);
                    if (!table) {
                        return reportError("slice zones", table.error());
                    }
                    request.set_table_json(*table);
                }
                v1::ZonedSlice zoned;
                const auto status = stub->MapZones(context.get(), request, &zoned);
                if (!status.ok()) {
                    return reportStatus("slice zones", status);
                }
                if (auto ok = writeBytes(o->output, zoned.zoned_png()); !ok) {
                    return reportError("slice zones", ok.error());
                }
                if (!o->labelsOut.empty()) {
                    if (auto ok = writeBytes(o->labelsOut, zoned.labels_png()); !ok) {
                        return reportError("slice zones", ok.error());
                    }
                }
                return kExitOk;
            }
            if (registration->parsed()) {
                v1::GetRegistrationRequest request;
                request.set_session_id(o->target.session);
                request.set_index(o->target.index);
                v1::Registration r;
                const auto status = stub->GetRegistration(context.get(), request, &r);
                if (!status.ok()) {
                    return reportStatus("slice registration", status);
                }
                fmt::print("{}\n", registrationJson(r).dump());
                return kExitOk;
            }
            if (transform->parsed()) {
                v1::SetTransformRequest request;
                request.set_session_id(o->target.session);
                request.set_index(o->target.index);
                if (!o->matrix.empty()) {
                    request.set_transform_json(o->matrix);
                } else {
                    request.mutable_nudge()->set_rotation_deg(o->nudgeRotate);
                    request.mutable_nudge()->set_tx(o->nudgeTx);
                    request.mutable_nudge()->set_ty(o->nudgeTy);
                }
                v1::Registration r;
                const auto status = stub->SetTransform(context.get(), request, &r);
                if (!status.ok()) {
                    return reportStatus("slice transform", status);
                }
                fmt::print("{}\n", registrationJson(r).dump());
                return kExitOk;
            }
            v1::BlinkSlicesRequest request;
            request.set_session_id(o->target.session);
            request.set_index(o->target.index);
            request.set_mode(o->mode);
            request.set_opacity(o->opacity);
            v1::BlinkImage image;
            const auto status = stub->BlinkSlices(context.get(), request, &image);
            if (!status.ok()) {
                return reportStatus("slice blink", status);
            }
            if (auto ok = writeBytes(o->output, image.png()); !ok) {
                return reportError("slice blink", ok.error());
            }
            return kExitOk;
        }};
}

Command addPreviewCommand(CLI::App& app) {
    // The session's segmentation options (daemon/parameters/processing_parameters.h) but the
    // mark value, which a mask does not show.
    static const std::vector<daemon::SegmentationField> fields = [] {
        std::vector<daemon::SegmentationField> shown;
        for (const auto& field : daemon::segmentationFields()) {
            if (field.api != "mark_value") {
                shown.push_back(field);
            }
        }
        return shown;
    }();
    struct Options {
        SliceTarget target;
        std::optional<int> threshold;
        daemon::SegmentationParameters segmentation;
        ParameterTexts texts;
        std::string output;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "preview", "Segmentation preview of a session's slice with given parameters");
    addTarget(sub, o->target);
    sub->add_option("--threshold", o->threshold, "Gray level (default: Otsu's suggestion)");
    addParameterOptions(*sub, fields, o->segmentation, o->texts);
    addFormerDiskOption(*sub, o->segmentation);
    sub->add_option("-o,--output", o->output, "Mask over the slice (.png)")
        ->check(outputPath())
        ->required();
    return Command{
        sub, [o] {
            v1::PreviewSegmentationRequest request;
            request.set_session_id(o->target.session);
            request.set_index(o->target.index);
            if (auto ok = readParameterTexts(fields, o->texts, o->segmentation); !ok) {
                return reportError("preview", ok.error());
            }
            auto* p = request.mutable_parameters();
            api::toApi(api::allOf(fields), o->segmentation, p);
            if (o->threshold) {
                p->set_threshold(*o->threshold);
            }
            v1::SegmentationPreview preview;
            auto context = contextWithDeadline(std::chrono::seconds(120));
            const auto status = connect()->PreviewSegmentation(context.get(), request, &preview);
            if (!status.ok()) {
                return reportStatus("preview", status);
            }
            if (auto ok = writeBytes(o->output, preview.png()); !ok) {
                return reportError("preview", ok.error());
            }
            fmt::print("{}\n", nlohmann::json{{"threshold", preview.threshold()},
                                              {"threshold_source",
                                               preview.threshold_suggested() ? "otsu" : "given"},
                                              {"objects", preview.objects()},
                                              {"object_pixels", preview.object_pixels()}}
                                   .dump());
            return kExitOk;
        }};
}

Command addImportCommand(CLI::App& app) {
    struct Options {
        std::int64_t session = 0;
        std::vector<std::string> files;
        double thickness = 0;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub =
        app.add_subcommand("import", "Add existing image files to a session as its next slices");
    sub->add_option("--session", o->session, "Session id")->required();
    sub->add_option("FILES", o->files,
                    "TIFF, PNG, JPEG or whole-slide files (read at the session's pixel size), in "
                    "stack order")
        ->required();
    sub->add_option("--thickness", o->thickness, "µm (0 = the session's default)")
        ->capture_default_str();
    return Command{sub, [o] {
                       auto stub = connect();
                       for (const auto& file : o->files) {
                           auto bytes = importBytes(*stub, o->session, file);
                           if (!bytes) {
                               return reportError("import", bytes.error());
                           }
                           v1::ImportSliceRequest request;
                           request.set_session_id(o->session);
                           request.set_image(std::move(bytes->bytes));
                           request.set_name(bytes->name);
                           request.set_thickness_um(o->thickness);
                           v1::Slice slice;
                           auto context = contextWithDeadline(std::chrono::seconds(120));
                           const auto status = stub->ImportSlice(context.get(), request, &slice);
                           if (!status.ok()) {
                               return reportStatus("import", status);
                           }
                           fmt::print("{}\n", sliceJson(slice).dump());
                       }
                       return kExitOk;
                   }};
}

}  // namespace microvol::cli
