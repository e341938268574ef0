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
