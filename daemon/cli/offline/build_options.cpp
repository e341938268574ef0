#include "daemon/cli/offline/build_options.h"

#include <sstream>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/parameters/processing_pipeline.h"
#include "pipeline/export/export_format.h"
#include "pipeline/register/series_registrar.h"

namespace microvol::cli {

Result<std::vector<double>> parseThicknesses(const std::string& text, std::size_t count) {
    std::vector<double> values;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        try {
            std::size_t used = 0;
            values.push_back(std::stod(item, &used));
            if (used != item.size()) {
                throw std::invalid_argument(item);
            }
        } catch (const std::exception&) {
            return fail(ErrorCode::InvalidArgument, "thickness '{}' is not a number", item);
        }
    }
    if (values.size() == 1) {
        values.assign(count, values.front());
    }
    if (values.size() != count) {
        return fail(ErrorCode::InvalidArgument,
                    "give one thickness for all slices or one per slice: {} slices, {} thicknesses",
                    count, values.size());
    }
    for (std::size_t k = 0; k < values.size(); ++k) {
        if (!(values[k] > 0) || values[k] > 1000) {
            return fail(ErrorCode::InvalidArgument,
                        "slice {}: thickness must be > 0 µm (and <= 1000), got {}", k, values[k]);
        }
    }
    return values;
}

Result<pipeline::ReferenceChoice> parseReference(const std::string& text) {
    if (text == "first") {
        return pipeline::ReferenceChoice{pipeline::ReferenceChoice::Kind::First, 0};
    }
    if (text == "middle") {
        return pipeline::ReferenceChoice{pipeline::ReferenceChoice::Kind::Middle, 0};
    }
    try {
        return pipeline::ReferenceChoice{pipeline::ReferenceChoice::Kind::Index, std::stoi(text)};
    } catch (const std::exception&) {
        return fail(ErrorCode::InvalidArgument,
                    "reference '{}' must be first, middle or a slice index", text);
    }
}

Status checkPixelSize(double um) {
    if (!(um > 0) || um > 1000) {
        return fail(ErrorCode::InvalidArgument, "pixel size must be > 0 µm, got {}", um);
    }
    return {};
}

Result<ResolvedChain> buildChain(const BuildOptions& options, const cv::Mat& first) {
    auto chain = resolveChain(options.chain, first);
    if (chain && !options.segment) {
        chain->params.segment.reset();
    }
    return chain;
}

bool registers(const BuildOptions& options) {
    auto registration = daemon::parseRegistration(options.registration);
    return !registration || *registration != daemon::Registration::None;
}

Result<pipeline::RegistrationParams> buildRegistration(const BuildOptions& options) {
    ChainOptions record = options.chain;
    if (auto ok = record.readTexts(); !ok) {
        return tl::unexpected(ok.error());
    }
    auto registration = daemon::parseRegistration(options.registration);
    if (!registration) {
        return tl::unexpected(registration.error());
    }
    record.processing.registration = *registration;
    return daemon::registrarParamsOf(record.processing).registration;
}

bool writesOmeZarr(const std::string& output) {
    return pipeline::exportFormatOfName(output) == pipeline::ExportFormat::OmeZarr;
}

Status checkVolumeOutput(const std::string& output) {
    const auto format = pipeline::exportFormatOfName(output);
    if (format == pipeline::ExportFormat::OmeTiff || format == pipeline::ExportFormat::OmeZarr) {
        return {};
    }
    return fail(ErrorCode::InvalidArgument,
                "-o {}: a volume is written as OME-TIFF (a name ending in .ome.tif) or as an "
                "OME-Zarr store (.ome.zarr){}",
                output,
                format ? "; `microvol export VOLUME -o NAME.ply|.stl` makes a mesh of it" : "");
}

void addBuildOptions(CLI::App& sub, BuildOptions& o) {
    sub.add_option("INPUTS", o.inputs, "Slice images in stack order, or directories of them")
        ->required();
    sub.add_option("--thickness", o.thickness,
                   "Section thickness in µm: one value, or one per slice separated by commas")
        ->required();
    sub.add_option("--pixel-size", o.pixelSize,
                   "Pixel size in the specimen plane, µm (whole-slide files are read at it)")
        ->required();
    sub.add_option("--register", o.registration, "none|translation|rigid|similarity|affine|elastic")
        ->capture_default_str();
    addParameterOptions(sub, daemon::registrationRuleFields(), o.chain.processing, o.chain.texts);
    sub.add_option("--reference", o.reference, "Reference slice: first, middle or an index")
        ->capture_default_str();
    addChainOptions(sub, o.chain);
    sub.add_flag("--segment", o.segment,
                 "Segment nuclei, merge them into the slices and keep them as the volume's "
                 "nuclei channel");
    addZoneOptions(sub, o.zones);
}

std::string transformsReport(const std::vector<SliceReport>& slices) {
    nlohmann::json report;
    for (const auto& slice : slices) {
        nlohmann::json entry{
            {"source", slice.source},
            {"thickness_um", slice.thicknessUm},
            {"to_previous", nlohmann::json::parse(pipeline::toJson(slice.toPrevious))},
            {"to_reference", nlohmann::json::parse(pipeline::toJson(slice.toReference))}};
        if (slice.zonesSource) {
            entry["zones_source"] = *slice.zonesSource;
        }
        report["slices"].push_back(std::move(entry));
    }
    return report.dump(2);
}

void printReviewNotes(const std::vector<SliceReport>& slices, const std::string& prefix) {
    for (std::size_t k = 0; k < slices.size(); ++k) {
        const pipeline::Transform2D& pair = slices[k].toPrevious;
        if (k > 0 && pair.needsReview) {
            fmt::print(stderr, "{}: slice {} -> {}: score {:.3f}, needs review: {}\n", prefix, k,
                       k - 1, pair.score, pair.review);
        }
        if (slices[k].toReference.needsReview) {
            fmt::print(stderr, "{}: slice {}: {}\n", prefix, k, slices[k].toReference.review);
        }
    }
}

}  // namespace microvol::cli
