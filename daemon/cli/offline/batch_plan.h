#pragma once

// A batch reconstruction's plan and its work directory (shared storage every node sees):
//     plan.json              the build's arguments (inputs as absolute paths, the threshold
//                            resolved), the slice count; written once, read by every task
//     slices/NNNN.tif        slice N after the 2D chain (the chain task of slice N)
//     slices/NNNN-nuclei.png its nuclei mask, with --segment
//     slices/NNNN-enhanced.tif  with --outlines: its chain's first half (median, contrast), what
//                            the stack task finishes with the slice's zones
//     pairs/NNNN.json        slice N's registrations to the slices before it (its pairs task)
//     stack/NNNN.tif, NNNN-zones.png  with --outlines: slice N zoned, and its zone labels, in
//                            its own frame (the stack task's first pass)
//     logs/                  the Slurm tasks' output
// and the volume, the OME-Zarr store or OME-TIFF the build's -o names (the stack task). Every file
// appears whole or not at all (atomic_file.h), so a task that exists is done, and a resubmitted
// batch redoes exactly the ones that do not.

#include <filesystem>
#include <string>
#include <vector>

#include "daemon/cli/offline/build_options.h"
#include "pipeline/core/error.h"

namespace microvol::cli {

enum class BatchStage { Chain, Pairs, Stack };

Result<BatchStage> parseBatchStage(const std::string& name);
const char* batchStageName(BatchStage stage);

struct BatchPlan {
    std::filesystem::path work;
    std::vector<std::string> buildArgs;  // as `microvol build` takes them
    BuildOptions options;                // buildArgs parsed
    std::vector<std::filesystem::path> inputs;
    std::vector<double> thicknesses;

    int slices() const { return static_cast<int>(inputs.size()); }
    bool registers() const { return cli::registers(options); }
    bool zones() const { return options.zones.enabled(); }
    std::filesystem::path processedPath(int index) const;
    std::filesystem::path nucleiPath(int index) const;
    std::filesystem::path enhancedPath(int index) const;
    std::filesystem::path zonedPath(int index) const;
    std::filesystem::path zoneLabelsPath(int index) const;
    std::filesystem::path pairsPath(int index) const;
    std::filesystem::path output() const { return options.output; }
    // Whether a task's result is there (the stack task's: the store).
    bool done(BatchStage stage, int index = 0) const;
    // The indices of a stage's tasks that are not done (pairs: slices 1..n-1; stack: {0}).
    std::vector<int> missing(BatchStage stage) const;
};

// Parses `buildArgs` as `microvol build` would (every build option and -o) and checks them for
// a batch: a volume's output name; the outlines' slices in the series and their files there (their
// paths made absolute, as the inputs'). Errors name the argument.
Result<BatchPlan> planFromArgs(const std::filesystem::path& work, std::vector<std::string> args);

// plan.json in `work`; NotFound when there is none.
Result<BatchPlan> loadPlan(const std::filesystem::path& work);
Status savePlan(const BatchPlan& plan);

}  // namespace microvol::cli
