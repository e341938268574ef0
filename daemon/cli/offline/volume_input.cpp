#include "daemon/cli/offline/volume_input.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>

#include <fmt/core.h>

#include "pipeline/core/memory_budget.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr_reader.h"

namespace microvol::cli {

void addVolumeInputOptions(CLI::App& command, VolumeInputOptions& o) {
    command.add_option("--level", o.level,
                       "OME-Zarr input: read this pyramid level (0 = full resolution; default: "
                       "the finest within --max-memory, or 0 for an export to OME-TIFF or "
                       "OME-Zarr, which reads a section at a time)");
    command.add_option("--max-memory", o.maxMemoryMbytes,
                       "OME-Zarr input read a level whole (a render, a mesh): MiB it may take "
                       "(default: a quarter of the machine's memory or of its control group's "
                       "limit)");
}

namespace {

Status checkRanges(const VolumeInputOptions& o) {
    if (o.level < -1 || !(o.maxMemoryMbytes >= 0) || !std::isfinite(o.maxMemoryMbytes)) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: --level must be >= 0 and --max-memory >= 0 MiB, got {} and {}", o.path,
                    o.level, o.maxMemoryMbytes);
    }
    return {};
}

nlohmann::json describeLevel(int level, int levels, int width, int height, int depth,
                             double spacingXUm, double spacingYUm, double meanThicknessUm) {
    return {{"volume_level", level},
            {"volume_levels", levels},
            {"volume_size", {width, height, depth}},
            {"volume_spacing_um", {spacingXUm, spacingYUm, meanThicknessUm}}};
}

bool isStoreInput(const VolumeInputOptions& o) {
    std::error_code ec;
    return std::filesystem::is_directory(o.path, ec);
}

Status checkTiffOptions(const VolumeInputOptions& o) {
    if (o.level >= 0 || o.maxMemoryMbytes > 0) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: --level and --max-memory apply to OME-Zarr stores; an OME-TIFF has one "
                    "resolution",
                    o.path);
    }
    return {};
}

}  // namespace

Result<VolumeInput> readVolumeInput(const VolumeInputOptions& o) {
    if (auto ok = checkRanges(o); !ok) {
        return tl::unexpected(ok.error());
    }
    if (!isStoreInput(o)) {
        if (auto ok = checkTiffOptions(o); !ok) {
            return tl::unexpected(ok.error());
        }
        auto volume = pipeline::readOmeTiff(o.path);
        if (!volume) {
            return tl::unexpected(volume.error().withContext(o.path));
        }
        return VolumeInput{std::move(*volume), 0, 1};
    }
    auto store = pipeline::OmeZarrReader::open(o.path);
    if (!store) {
        return tl::unexpected(store.error());
    }
    const std::uint64_t budget = o.maxMemoryMbytes > 0
                                     ? static_cast<std::uint64_t>(o.maxMemoryMbytes * 1048576.0)
                                     : defaultVolumeMemoryBytes();
    auto level = o.level >= 0 ? Result<int>(o.level) : store->finestLevelWithin(budget);
    if (!level) {
        return tl::unexpected(level.error());
    }
    auto volume = store->readLevel(*level);
    if (!volume) {
        return tl::unexpected(volume.error());
    }
    return VolumeInput{std::move(*volume), *level, store->levels()};
}

nlohmann::json describeVolumeInput(const VolumeInput& input) {
    const pipeline::Volume& v = input.volume;
    return describeLevel(input.level, input.levels, v.width(), v.height(), v.depth(),
                         v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm());
}

Result<VolumeSections> openVolumeSections(const VolumeInputOptions& o) {
    if (auto ok = checkRanges(o); !ok) {
        return tl::unexpected(ok.error());
    }
    if (!isStoreInput(o)) {
        if (auto ok = checkTiffOptions(o); !ok) {
            return tl::unexpected(ok.error());
        }
        auto reader = pipeline::OmeTiffReader::open(o.path);
        if (!reader) {
            return tl::unexpected(reader.error());
        }
        auto shared = std::make_shared<pipeline::OmeTiffReader>(std::move(*reader));
        return VolumeSections{shared->shape(), [shared](int z) { return shared->readSection(z); },
                              0, 1};
    }
    if (o.maxMemoryMbytes > 0) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: --max-memory bounds a level read whole (render, a mesh); an export to "
                    "OME-TIFF or OME-Zarr reads the store a section at a time (give --level for "
                    "a coarser one)",
                    o.path);
    }
    auto opened = pipeline::OmeZarrReader::open(o.path);
    if (!opened) {
        return tl::unexpected(opened.error());
    }
    // The cursor points at its reader: both live, unmoved, in one shared place.
    struct Store {
        pipeline::OmeZarrReader reader;
        std::optional<pipeline::OmeZarrReader::SectionCursor> cursor;
    };
    auto store = std::make_shared<Store>(Store{std::move(*opened), std::nullopt});
    const int level = std::max(o.level, 0);
    auto cursor = store->reader.sections(level);
    if (!cursor) {
        return tl::unexpected(cursor.error());
    }
    store->cursor.emplace(std::move(*cursor));
    const pipeline::OmeZarrReader& reader = store->reader;
    const pipeline::ZarrLevel& shape = reader.level(level);
    return VolumeSections{
        {shape.width, shape.height, reader.bits(), shape.spacingXUm, shape.spacingYUm,
         reader.thicknessesUm(), false, reader.labelChannels()},
        [store](int z) -> Result<pipeline::OmeTiffSection> {
            auto read = store->cursor->read(z);
            if (!read) {
                return tl::unexpected(read.error());
            }
            return pipeline::OmeTiffSection{std::move(read->density), {}, std::move(read->labels)};
        },
        level,
        reader.levels()};
}

nlohmann::json describeVolumeSections(const VolumeSections& input) {
    const pipeline::OmeTiffShape& s = input.shape;
    return describeLevel(input.level, input.levels, s.width, s.height,
                         static_cast<int>(s.thicknessesUm.size()), s.spacingXUm, s.spacingYUm,
                         pipeline::meanThicknessOf(s.thicknessesUm));
}

}  // namespace microvol::cli
