// `microvol batch --slurm` on a real one-node Slurm (slurm-wlm, munge) started by the test:
// the chain, pairs and stack jobs write the OME-Zarr store that the single-process `microvol
// build` writes, byte for byte; with one task made to fail (its section truncated), the run
// reports it and the jobs after it, and the same command run again submits only what is
// missing and completes. The cluster's MaxArraySize is 4, so the six sections' stages are split
// into arrays of task indices below it.

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <fmt/format.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/io/file_list.h"
#include "tests/support/file_tree.h"
#include "tests/support/scratch.h"
#include "tests/support/slurm_cluster.h"
#include "tests/support/test_data.h"

namespace microvol {
namespace {

namespace fs = std::filesystem;

TEST(SlurmBatchTest, TheJobsWriteTheBuildsStoreAndARerunRedoesTheFailedTask) {
    testing::SlurmCluster cluster(/*maxArraySize=*/4);
    if (!cluster.skipReason().empty()) {
        GTEST_SKIP() << "no Slurm here: " << cluster.skipReason();
    }
    ASSERT_TRUE(cluster.ready()) << "the one-node cluster did not become idle:\n" << cluster.logs();
    testing::ScratchDir dir("mv-cluster");
    const auto sample = *pipeline::expandSliceInputs({testing::sampleSeriesDir()});
    const fs::path series = dir.path() / "series";
    fs::create_directories(series);
    for (std::size_t k = 0; k < 6; ++k) {
        fs::copy_file(sample[k], series / sample[k].filename());
    }
    for (const char* sub : {"b", "t"}) {
        fs::create_directories(dir.path() / sub);
    }
    const std::string cli = std::string(MICROVOL_CLI);
    const std::string args = " " + series.string() + " --thickness 50 --pixel-size 4 --segment";
    const auto built = testing::runCommand(cli + " build" + args + " -o " + dir / "b/vol.ome.zarr");
    ASSERT_EQ(built.exitCode, 0) << built.output;

    // Slice 4: the first task of the chain's second array (array index 0, offset 4).
    const fs::path victim = series / sample[4].filename();
    const std::string whole = testing::fileBytes(victim);
    std::ofstream(victim, std::ios::binary | std::ios::trunc) << whole.substr(0, whole.size() / 2);
    const std::string batch = cluster.prefix() + cli + " batch" + args + " -o " +
                              dir / "t/vol.ome.zarr" + " --work " + dir / "w" + " --slurm";
    const auto failed = testing::runCommand(batch);
    EXPECT_NE(failed.exitCode, 0);
    EXPECT_NE(failed.output.find("chain task 4 failed: microvol batch-task: chain task 4:"),
              std::string::npos)
        << failed.output;
    EXPECT_NE(failed.output.find("stack task 0 did not run"), std::string::npos) << failed.output;
    EXPECT_TRUE(fs::exists(dir.path() / "w/slices/0005.tif"));  // the other chain tasks ran
    EXPECT_TRUE(fs::exists(dir.path() / "w/slices/0003.tif"));
    EXPECT_FALSE(fs::exists(dir.path() / "w/slices/0004.tif"));

    std::ofstream(victim, std::ios::binary | std::ios::trunc) << whole;
    // The rerun sizes the jobs: one CPU for each array task, more for the stack job alone (its
    // option after the common one). The node has the machine's CPUs.
    const unsigned stackCpus = std::min(2u, std::max(1u, std::thread::hardware_concurrency()));
    const auto rerun =
        testing::runCommand(batch + " --sbatch=--cpus-per-task=1" +
                            fmt::format(" --stack-sbatch=--cpus-per-task={}", stackCpus));
    ASSERT_EQ(rerun.exitCode, 0) << rerun.output << cluster.logs();
    const auto report = nlohmann::json::parse(rerun.output);
    EXPECT_EQ(report["tasks_to_run"], nlohmann::json({{"chain", 1}, {"pairs", 5}, {"stack", 1}}));
    EXPECT_EQ(report["jobs"]["chain"].size(), 1u);
    EXPECT_EQ(report["jobs"]["pairs"].size(), 2u);  // pairs 1-3, then 4-5 as array indices 0-1
    // Written by Slurm: the task's output, ending with what it cost.
    const std::string log = testing::fileBytes(dir.path() / "w/logs/chain-4+0.log");
    EXPECT_NE(log.find(R"("index":4,"peak_rss_mb":)"), std::string::npos) << log;
    const std::string pairLog = testing::fileBytes(dir.path() / "w/logs/pairs-4+1.log");
    EXPECT_NE(pairLog.find(R"("index":5,"peak_rss_mb":)"), std::string::npos) << pairLog;
    // The cores each task used (SLURM_CPUS_PER_TASK from its job's --cpus-per-task).
    EXPECT_NE(log.find(R"({"cpus":1,"index":4,)"), std::string::npos) << log;
    const std::string stackLog = testing::fileBytes(dir.path() / "w/logs/stack.log");
    EXPECT_NE(stackLog.find(fmt::format(R"({{"cpus":{},"index":0,)", stackCpus)), std::string::npos)
        << stackLog;
    EXPECT_TRUE(testing::sameTree(dir.path() / "b/vol.ome.zarr", dir.path() / "t/vol.ome.zarr"));
}

}  // namespace
}  // namespace microvol
