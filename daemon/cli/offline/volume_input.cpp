#include "daemon/cli/offline/volume_input.h"

#include <cmath>

#include <fmt/core.h>

#include "pipeline/core/memory_budget.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr_reader.h"

namespace microvol::cli {

void addVolumeInputOptions(CLI::App& command, VolumeInputOptions& o) {
    command.add_option("--level", o.level,
                       "OME-Zarr input: read this pyramid level (0 = full resolution; default: "
                       "the finest within --max-memory)");
    command.add_option("--max-memory", o.maxMemoryMbytes,
                       "OME-Zarr input: MiB the volume read may take (default: a quarter of the "
                       "machine's memory)");
}

Result<VolumeInput> readVolumeInput(const VolumeInputOptions& o) {
    if (o.level < -1 || !(o.maxMemoryMbytes >= 0) || !std::isfinite(o.maxMemoryMbytes)) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: --level must be >= 0 and --max-memory >= 0 MiB, got {} and {}", o.path,
                    o.level, o.maxMemoryMbytes);
    }
    std::error_code ec;
    if (!std::filesystem::is_directory(o.path, ec)) {
        if (o.level >= 0 || o.maxMemoryMbytes > 0) {
            return fail(ErrorCode::InvalidArgument,
                        "{}: --level and --max-memory apply to OME-Zarr stores; an OME-TIFF has "
                        "one resolution",
                        o.path);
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
    return {{"volume_level", input.level},
            {"volume_levels", input.levels},
            {"volume_size", {v.width(), v.height(), v.depth()}},
            {"volume_spacing_um", {v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm()}}};
}

}  // namespace microvol::cli
