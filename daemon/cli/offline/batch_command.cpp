// microvol batch BUILD-ARGS... --work DIR [--slurm [--sbatch=OPTION]... [--stack-sbatch=OPTION]...
//                                         [--no-wait]]
//     `microvol build` as separate tasks (batch_tasks.h) with their results in DIR: on this
//     machine, or with --slurm as Slurm jobs — an array of chain tasks, an array of pairs tasks
//     after it, the stack task after that. Run again, it redoes only the tasks whose results
//     are missing; the volume is the one `build` makes from the same arguments, byte for byte.
// microvol batch-task --work DIR --stage chain|pairs|stack [--index N | --index-offset B]
//     One task of a plan, what each Slurm job runs (N: B + SLURM_ARRAY_TASK_ID).

#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <fmt/ranges.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "daemon/cli/offline/batch_plan.h"
#include "daemon/cli/offline/batch_tasks.h"
#include "daemon/cli/offline/slurm.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/section_file.h"

namespace microvol::cli {

namespace {

namespace fs = std::filesystem;
constexpr std::string_view kName = "batch";
// Slurm refuses array task indices from its MaxArraySize up (1001 by default), so a stage's
// tasks go in arrays of at most that many: task N in the array of base B = N - N % size, as
// its array index N - B (batch-task adds B back). Each array's tasks log to
// logs/<stage>-<N>.log in the first array and logs/<stage>-<B>+<N - B>.log in the others
// (Slurm's --output knows only the array index).
struct TaskArrays {
    int size = 1001;  // MaxArraySize
    int base(int index) const { return index - index % size; }
    fs::path log(const fs::path& work, BatchStage stage, int index) const {
        if (stage == BatchStage::Stack) {
            return work / "logs" / "stack.log";
        }
        const int b = base(index);
        return work / "logs" /
               (b == 0 ? fmt::format("{}-{}.log", batchStageName(stage), index)
                       : fmt::format("{}-{}+{}.log", batchStageName(stage), b, index - b));
    }
    // What sbatch --output is given for the array of base `b`.
    fs::path logPattern(const fs::path& work, BatchStage stage, int b) const {
        return work / "logs" /
               (b == 0 ? fmt::format("{}-%a.log", batchStageName(stage))
                       : fmt::format("{}-{}+%a.log", batchStageName(stage), b));
    }
};

struct BatchOptions {
    std::string work;
    bool slurm = false;
    std::vector<std::string> sbatch;       // every job
    std::vector<std::string> stackSbatch;  // the stack job too, after those
    bool noWait = false;
};

// The plan for these arguments: the one in the work directory if it was made from them (a
// rerun), else a new one with the threshold resolved on the first slice (as build does) and
// saved.
Result<BatchPlan> planFor(const fs::path& work, const std::vector<std::string>& given) {
    auto asked = planFromArgs(work, given);
    if (!asked) {
        return asked;
    }
    if (auto existing = loadPlan(work);
        existing || existing.error().code() != ErrorCode::NotFound) {
        if (!existing) {
            return existing;
        }
        // A rerun: the same arguments, whatever threshold the first run resolved.
        std::vector<std::string> args = asked->buildArgs;
        if (!asked->options.chain.threshold && existing->options.chain.threshold) {
            args.insert(args.end(),
                        {"--threshold", std::to_string(*existing->options.chain.threshold)});
        }
        auto expected = planFromArgs(work, args);  // in the plan's order of arguments
        if (!expected || expected->buildArgs != existing->buildArgs) {
            return fail(ErrorCode::AlreadyExists,
                        "{}: holds the plan of a batch with other arguments; give the same "
                        "arguments to finish it, or another --work directory",
                        work.string());
        }
        return existing;
    }
    std::vector<std::string> args = asked->buildArgs;
    if (!asked->options.chain.threshold) {
        auto first = pipeline::readSection(asked->inputs.front(), 0, asked->options.pixelSize);
        if (!first) {
            return tl::unexpected(first.error());
        }
        auto chain = buildChain(asked->options, first->image);
        if (!chain) {
            return tl::unexpected(chain.error());
        }
        if (chain->params.segment) {
            args.insert(args.end(),
                        {"--threshold", std::to_string(chain->params.segment->threshold)});
        }
    }
    auto plan = planFromArgs(work, args);
    if (!plan) {
        return plan;
    }
    if (auto ok = savePlan(*plan); !ok) {
        return tl::unexpected(ok.error());
    }
    return plan;
}

// The stage's missing tasks here, in parallel; the first error stops the stage.
Status runLocally(const BatchPlan& plan, BatchStage stage, TerminalProgress& progress) {
    const auto missing = plan.missing(stage);
    std::mutex mutex;
    std::optional<Error> error;
    std::atomic<int> done{0};
    tbb::parallel_for(std::size_t{0}, missing.size(), [&](std::size_t k) {
        auto ok = runBatchTask(plan, stage, missing[k]);
        std::lock_guard lock(mutex);
        if (!ok && !error) {
            error = ok.error();
        }
        progress.update(fmt::format("{} tasks", batchStageName(stage)),
                        static_cast<std::uint64_t>(++done), missing.size());
    });
    if (error) {
        return tl::unexpected(*error);
    }
    return {};
}

std::string lastLine(const fs::path& log) {
    std::ifstream in(log);
    std::string line;
    std::string last;
    while (std::getline(in, line)) {
        if (!line.empty()) {
            last = line;
        }
    }
    return last;
}

// What is still missing after the jobs ended, each task with the last line of its log.
Error unfinished(const BatchPlan& plan, const TaskArrays& arrays) {
    std::string what;
    for (const BatchStage stage : {BatchStage::Chain, BatchStage::Pairs, BatchStage::Stack}) {
        for (const int index : plan.missing(stage)) {
            const fs::path log = arrays.log(plan.work, stage, index);
            std::error_code ec;
            const std::string said = fs::exists(log, ec) ? lastLine(log) : "";
            what += fmt::format("; {} task {} {}", batchStageName(stage), index,
                                said.empty() ? "did not run" : "failed: " + said);
        }
    }
    return Error(ErrorCode::FailedPrecondition,
                 fmt::format("{}: not finished{}; run the same command again to redo only these",
                             plan.work.string(), what));
}

// The job ids a run recorded in the work directory (none when it has no record).
std::vector<std::string> readJobIds(const fs::path& file) {
    std::ifstream in(file);
    try {
        return in ? nlohmann::json::parse(in).get<std::vector<std::string>>()
                  : std::vector<std::string>{};
    } catch (const nlohmann::json::exception&) {
        return {};
    }
}

struct Submitted {
    std::vector<std::string> chain, pairs, stack;
};

Result<Submitted> submitToSlurm(const BatchPlan& plan, const BatchOptions& o,
                                const TaskArrays& arrays) {
    const std::string self = fs::read_symlink("/proc/self/exe").string();
    Submitted jobs;
    std::vector<std::string> before;  // the jobs the next stage waits for
    for (const BatchStage stage : {BatchStage::Chain, BatchStage::Pairs, BatchStage::Stack}) {
        const auto missing = plan.missing(stage);
        std::vector<std::string>& ids = stage == BatchStage::Chain   ? jobs.chain
                                        : stage == BatchStage::Pairs ? jobs.pairs
                                                                     : jobs.stack;
        for (std::size_t from = 0; from < missing.size();) {
            SlurmSubmission job;
            job.name = fmt::format("microvol-{}", batchStageName(stage));
            job.chdir = plan.work;
            job.afterOk = before;
            job.options = o.sbatch;
            job.command = {self,      "batch-task",         "--work", plan.work.string(),
                           "--stage", batchStageName(stage)};
            if (stage == BatchStage::Stack) {
                job.log = arrays.log(plan.work, stage, 0);
                job.command.insert(job.command.end(), {"--index", "0"});
                job.options.insert(job.options.end(), o.stackSbatch.begin(), o.stackSbatch.end());
                from = missing.size();
            } else {
                const int base = arrays.base(missing[from]);
                for (; from < missing.size() && arrays.base(missing[from]) == base; ++from) {
                    job.array.push_back(missing[from] - base);
                }
                job.log = arrays.logPattern(plan.work, stage, base);
                job.command.insert(job.command.end(), {"--index-offset", std::to_string(base)});
            }
            auto id = submitSlurmJob(job);
            if (!id) {
                return tl::unexpected(id.error());
            }
            ids.push_back(*id);
        }
        if (!ids.empty()) {
            before.insert(before.end(), ids.begin(), ids.end());
        }
    }
    return jobs;
}

int runBatch(const BatchOptions& o, const std::vector<std::string>& buildArgs) {
    if (o.work.empty()) {
        return reportError(kName, Error(ErrorCode::InvalidArgument, "--work DIR is required"));
    }
    if (!o.slurm && (!o.sbatch.empty() || !o.stackSbatch.empty())) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        "--sbatch and --stack-sbatch are options for Slurm's "
                                        "jobs: give --slurm as well, or leave them out"));
    }
    auto plan = planFor(o.work, buildArgs);
    if (!plan) {
        return reportError(kName, plan.error());
    }
    nlohmann::json result{{"volume", plan->output().string()},
                          {"work", plan->work.string()},
                          {"slices", plan->slices()}};
    nlohmann::json tasks;
    for (const BatchStage stage : {BatchStage::Chain, BatchStage::Pairs, BatchStage::Stack}) {
        tasks[batchStageName(stage)] = plan->missing(stage).size();
    }
    result["tasks_to_run"] = tasks;
    if (!o.slurm) {
        TerminalProgress progress("batch");
        for (const BatchStage stage : {BatchStage::Chain, BatchStage::Pairs, BatchStage::Stack}) {
            if (auto ok = runLocally(*plan, stage, progress); !ok) {
                progress.end();
                return reportError(kName, ok.error());
            }
        }
    } else {
        if (!haveSbatch()) {
            return reportError(kName, Error(ErrorCode::Unavailable,
                                            "--slurm: sbatch is not on PATH (install slurm-client "
                                            "or run without --slurm)"));
        }
        // A rerun while the last run's jobs are queued would run their tasks twice.
        const fs::path jobsFile = plan->work / "jobs.json";
        if (auto earlier = readJobIds(jobsFile); !earlier.empty()) {
            auto active = activeSlurmJobs(earlier);
            if (!active) {
                return reportError(kName, active.error());
            }
            if (!active->empty()) {
                return reportError(
                    kName,
                    Error(ErrorCode::FailedPrecondition,
                          fmt::format("{}: jobs {} of this batch are still queued or running "
                                      "(squeue); wait for them, or scancel them",
                                      plan->work.string(), fmt::join(*active, ", "))));
            }
        }
        const TaskArrays arrays{slurmMaxArraySize()};
        auto jobs = submitToSlurm(*plan, o, arrays);
        if (!jobs) {
            return reportError(kName, jobs.error());
        }
        std::vector<std::string> all = jobs->chain;
        all.insert(all.end(), jobs->pairs.begin(), jobs->pairs.end());
        all.insert(all.end(), jobs->stack.begin(), jobs->stack.end());
        if (auto ok = pipeline::writeTextFile(jobsFile, nlohmann::json(all).dump()); !ok) {
            return reportError(kName, ok.error());
        }
        result["jobs"] = {{"chain", jobs->chain}, {"pairs", jobs->pairs}, {"stack", jobs->stack}};
        if (o.noWait) {
            fmt::print("{}\n", result.dump());
            return kExitOk;
        }
        if (auto ok = waitForSlurmJobs(all); !ok) {
            return reportError(kName, ok.error());
        }
        if (!plan->done(BatchStage::Stack)) {
            return reportError(kName, unfinished(*plan, arrays));
        }
    }
    fmt::print("{}\n", result.dump());
    return kExitOk;
}

int runBatchTaskCommand(const std::string& work, const std::string& stageName,
                        std::optional<int> index, int indexOffset) {
    constexpr std::string_view kTask = "batch-task";
    auto stage = parseBatchStage(stageName);
    if (!stage) {
        return reportError(kTask, stage.error());
    }
    if (!index) {
        const char* arrayIndex = std::getenv("SLURM_ARRAY_TASK_ID");
        if (arrayIndex == nullptr && *stage != BatchStage::Stack) {
            return reportError(kTask, Error(ErrorCode::InvalidArgument,
                                            "give --index, or run as a Slurm array task"));
        }
        index = arrayIndex == nullptr ? 0 : indexOffset + std::atoi(arrayIndex);
    }
    // The cores Slurm gave the task, not the node's.
    std::optional<tbb::global_control> cores;
    if (const char* cpus = std::getenv("SLURM_CPUS_PER_TASK"); cpus && std::atoi(cpus) > 0) {
        cores.emplace(tbb::global_control::max_allowed_parallelism,
                      static_cast<std::size_t>(std::atoi(cpus)));
    }
    auto plan = loadPlan(work);
    if (!plan) {
        return reportError(kTask, plan.error());
    }
    const auto start = std::chrono::steady_clock::now();
    if (auto ok = runBatchTask(*plan, *stage, *index); !ok) {
        return reportError(kTask, ok.error().withContext(
                                      fmt::format("{} task {}", batchStageName(*stage), *index)));
    }
    // Into the task's log: what it took, to size the jobs' --mem and --time by.
    rusage usage{};
    ::getrusage(RUSAGE_SELF, &usage);
    fmt::print(
        "{}\n",
        nlohmann::json{
            {"task", batchStageName(*stage)},
            {"index", *index},
            {"seconds",
             std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()},
            {"peak_rss_mb", static_cast<double>(usage.ru_maxrss) / 1024},
            {"cpus",
             tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)}}
            .dump());
    return kExitOk;
}

}  // namespace

Command addBatchCommand(CLI::App& app) {
    auto o = std::make_shared<BatchOptions>();
    CLI::App* sub = app.add_subcommand(
        "batch",
        "Run `build` as separate tasks, here or as Slurm jobs, into an OME-Zarr store or an "
        "OME-TIFF; the other arguments are build's");
    sub->add_option("--work", o->work,
                    "Work directory for the tasks' results (shared storage for --slurm)")
        ->required();
    sub->add_flag("--slurm", o->slurm,
                  "Submit the tasks to Slurm (sbatch) instead of running them");
    sub->add_option("--sbatch", o->sbatch,
                    "An sbatch option for every job, e.g. --sbatch=--partition=short (repeatable)");
    sub->add_option("--stack-sbatch", o->stackSbatch,
                    "An sbatch option for the stack job only, after the --sbatch ones, e.g. "
                    "--stack-sbatch=--cpus-per-task=8 (repeatable)");
    sub->add_flag("--no-wait", o->noWait, "With --slurm: return once the jobs are submitted");
    sub->allow_extras();  // the build's arguments
    return Command{sub, [o, sub] { return runBatch(*o, sub->remaining()); }};
}

Command addBatchTaskCommand(CLI::App& app) {
    struct Options {
        std::string work;
        std::string stage;
        std::optional<int> index;
        int indexOffset = 0;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand("batch-task", "One task of a batch (what its jobs run)");
    sub->add_option("--work", o->work, "The batch's work directory")->required();
    sub->add_option("--stage", o->stage, "chain, pairs or stack")->required();
    auto* index =
        sub->add_option("--index", o->index, "The slice (default: SLURM_ARRAY_TASK_ID + offset)");
    sub->add_option("--index-offset", o->indexOffset,
                    "Added to SLURM_ARRAY_TASK_ID (an array of a stage's later tasks)")
        ->check(CLI::NonNegativeNumber)
        ->excludes(index);
    return Command{
        sub, [o] { return runBatchTaskCommand(o->work, o->stage, o->index, o->indexOffset); }};
}

}  // namespace microvol::cli
