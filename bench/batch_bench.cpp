// Batch reconstruction against the single-process build (bench/README.md "Batch"): a synthetic
// series of RGB sections (tests/tools/synthetic_section.h, one seed per section) through
// `microvol build -o .ome.zarr`, `microvol batch` here, and `microvol batch --slurm` on a
// one-node Slurm started for the run (tests/support/slurm_cluster.h; root only, else skipped).
// Counters: sections per second of wall time, the peak resident memory of the build process
// and of the local batch process, and the largest of each kind of Slurm task (from the line
// each task prints into its log) — bounded by a section, not by the series.
//   Args: sections, side (px).

#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <nlohmann/json.hpp>

#include "pipeline/io/image_file.h"
#include "tests/support/scratch.h"
#include "tests/support/slurm_cluster.h"
#include "tests/tools/synthetic_section.h"

namespace {

namespace fs = std::filesystem;
using microvol::testing::fileBytes;

// The series, made once per size under the temporary directory and kept between runs; the
// sections are generated side by side, each written under a temporary name and renamed, so an
// interrupted run leaves no half-written section behind to be taken for a whole one.
fs::path series(int sections, int side) {
    const fs::path dir =
        fs::temp_directory_path() / fmt::format("microvol-bench-batch-{}x{}", sections, side);
    fs::create_directories(dir);
    tbb::parallel_for(0, sections, [&](int k) {
        const fs::path file = dir / fmt::format("s{:04}.tif", k);
        if (fs::exists(file)) {
            return;
        }
        microvol::testing::SyntheticOptions options;
        options.width = options.height = side;
        options.format = microvol::PixelFormat::RGB8;
        options.seed = static_cast<std::uint64_t>(k) + 1;
        options.nucleusCount = side * side / 3000;
        const fs::path partial = dir / fmt::format(".s{:04}.partial.tif", k);
        if (microvol::pipeline::writeImage(
                partial, microvol::testing::makeSyntheticSection(options).image)) {
            fs::rename(partial, file);
        }
    });
    return dir;
}

using Run = microvol::testing::MeasuredRun;

// Runs the CLI with `args` (split at spaces; the paths here have none), `slurmConf` in its
// environment when given, timing it and taking its peak resident memory.
Run runCli(const std::string& slurmConf, const std::string& args) {
    std::vector<std::string> words{MICROVOL_CLI};
    for (std::size_t from = 0; from < args.size();) {
        const auto to = std::min(args.find(' ', from), args.size());
        if (to > from) {
            words.push_back(args.substr(from, to - from));
        }
        from = to + 1;
    }
    std::vector<std::pair<std::string, std::string>> environment;
    if (!slurmConf.empty()) {
        environment.emplace_back("SLURM_CONF", slurmConf);
    }
    return microvol::testing::runMeasured(words, environment, "/dev/null");
}

std::string buildArgs(const fs::path& dir) {
    return dir.string() + " --thickness 5 --pixel-size 1 --segment";
}

void report(benchmark::State& state, const Run& run, int sections) {
    if (run.exitCode != 0) {
        state.SkipWithError("the command failed");
        return;
    }
    state.SetIterationTime(run.seconds);
    state.counters["sections_per_s"] = sections / run.seconds;
}

void BM_Build(benchmark::State& state) {
    const int sections = static_cast<int>(state.range(0));
    const fs::path dir = series(sections, static_cast<int>(state.range(1)));
    const fs::path out = dir.parent_path() / (dir.filename().string() + "-build");
    for (auto _ : state) {
        fs::remove_all(out);
        fs::create_directories(out);
        const Run run =
            runCli("", "build " + buildArgs(dir) + " -o " + (out / "v.ome.zarr").string());
        report(state, run, sections);
        state.counters["peak_rss_mb"] = run.peakRssMib;
    }
}

void BM_BatchHere(benchmark::State& state) {
    const int sections = static_cast<int>(state.range(0));
    const fs::path dir = series(sections, static_cast<int>(state.range(1)));
    const fs::path out = dir.parent_path() / (dir.filename().string() + "-here");
    for (auto _ : state) {
        fs::remove_all(out);
        fs::create_directories(out);
        const Run run =
            runCli("", "batch " + buildArgs(dir) + " -o " + (out / "v.ome.zarr").string() +
                           " --work " + (out / "work").string());
        report(state, run, sections);
        state.counters["peak_rss_mb"] = run.peakRssMib;
    }
}

// `cpusPerTask` (sbatch --cpus-per-task; 0: Slurm's default, one): how many of the node's CPUs
// each task takes, so how many tasks run at once.
void batchOnSlurm(benchmark::State& state, int cpusPerTask) {
    static microvol::testing::SlurmCluster cluster;
    if (!cluster.ready()) {
        state.SkipWithError(("no one-node Slurm here: " + cluster.skipReason()).c_str());
        return;
    }
    const int sections = static_cast<int>(state.range(0));
    const fs::path dir = series(sections, static_cast<int>(state.range(1)));
    const fs::path out = dir.parent_path() / (dir.filename().string() + "-slurm");
    const std::string cpus =
        cpusPerTask > 0 ? fmt::format(" --sbatch=--cpus-per-task={}", cpusPerTask) : "";
    for (auto _ : state) {
        fs::remove_all(out);
        fs::create_directories(out);
        const Run run = runCli(cluster.conf(), "batch " + buildArgs(dir) + " -o " +
                                                   (out / "v.ome.zarr").string() + " --work " +
                                                   (out / "work").string() + " --slurm" + cpus);
        report(state, run, sections);
        // The largest task of each kind, from the line each prints into its log.
        std::map<std::string, double> peak;
        for (const auto& entry : fs::directory_iterator(out / "work" / "logs")) {
            // A finished task's last line: the JSON object it prints when it ends.
            std::istringstream lines(fileBytes(entry.path()));
            std::string last;
            for (std::string line; std::getline(lines, line);) {
                last = line.empty() ? last : line;
            }
            if (last.empty() || last.front() != '{') {
                continue;
            }
            const auto task = nlohmann::json::parse(last);
            double& most = peak[task["task"].get<std::string>()];
            most = std::max(most, task["peak_rss_mb"].get<double>());
        }
        for (const auto& [task, mb] : peak) {
            state.counters[task + "_task_rss_mb"] = mb;
        }
    }
}

void BM_BatchSlurm(benchmark::State& state) {
    batchOnSlurm(state, 0);
}

// The same series with the node's CPUs spent on tasks side by side (one CPU each) or on the
// threads of one task at a time: how the batch scales with the tasks running at once.
void BM_BatchSlurmCpusPerTask(benchmark::State& state) {
    batchOnSlurm(state, static_cast<int>(state.range(2)));
}

void sizes(benchmark::internal::Benchmark* b) {
    b->ArgNames({"sections", "side"});
    b->Args({12, 2048})->Args({48, 2048})->Args({200, 2048})->Args({8, 8192});
    b->Iterations(1)->UseManualTime()->Unit(benchmark::kSecond);
}

}  // namespace

BENCHMARK(BM_Build)->Apply(sizes);
BENCHMARK(BM_BatchHere)->Apply(sizes);
BENCHMARK(BM_BatchSlurm)->Apply(sizes);
// The series: 200 whole 8192² sections (~30 GB of TIFF; the build would need ~200 GB of
// memory, so only the batch runs it).
BENCHMARK(BM_BatchSlurm)
    ->ArgNames({"sections", "side"})
    ->Args({200, 8192})
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kSecond);
BENCHMARK(BM_BatchSlurmCpusPerTask)
    ->ArgNames({"sections", "side", "cpus_per_task"})
    ->Args({48, 2048, 1})
    ->Args({48, 2048, 2})
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kSecond);
BENCHMARK_MAIN();
