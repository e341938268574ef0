#include "pipeline/export/export_format.h"

#include "pipeline/core/enum_names.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kNames{std::array<std::pair<ExportFormat, std::string_view>, 4>{{
    {ExportFormat::OmeTiff, "ome-tiff"},
    {ExportFormat::OmeZarr, "ome-zarr"},
    {ExportFormat::Ply, "ply"},
    {ExportFormat::Stl, "stl"},
}}};

}  // namespace

std::string_view exportFormatName(ExportFormat format) {
    return kNames.name(format);
}

Result<ExportFormat> parseExportFormat(std::string_view name) {
    return kNames.parse(name, "export: format");
}

std::optional<ExportFormat> exportFormatOfName(std::string_view path) {
    while (!path.empty() && path.back() == '/') {  // "x.ome.zarr/": the store itself
        path.remove_suffix(1);
    }
    const auto endsWith = [&](std::string_view suffix) {
        return path.size() > suffix.size() &&
               path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    if (endsWith(".tif") || endsWith(".tiff")) {
        return ExportFormat::OmeTiff;
    }
    if (endsWith(".zarr")) {
        return ExportFormat::OmeZarr;
    }
    if (endsWith(".ply")) {
        return ExportFormat::Ply;
    }
    if (endsWith(".stl")) {
        return ExportFormat::Stl;
    }
    return std::nullopt;
}

std::optional<MeshFormat> meshFormatOf(ExportFormat format) {
    switch (format) {
        case ExportFormat::Ply:
            return MeshFormat::Ply;
        case ExportFormat::Stl:
            return MeshFormat::Stl;
        case ExportFormat::OmeTiff:
        case ExportFormat::OmeZarr:
            return std::nullopt;
    }
    return std::nullopt;
}

}  // namespace microvol::pipeline
