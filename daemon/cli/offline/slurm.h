#pragma once

// Slurm, the scheduler most institute clusters run, driven through its own commands (sbatch,
// scontrol) as a user would drive it; SLURM_CONF and the rest of the environment pass through.

#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/core/error.h"

namespace microvol::cli {

struct SlurmSubmission {
    std::string name;                  // the job's name
    std::vector<int> array;            // array task indices (each < MaxArraySize); empty: one task
    std::vector<std::string> afterOk;  // jobs that must all succeed first (cancelled otherwise)
    std::filesystem::path log;         // output of every task (%a: the array index)
    std::filesystem::path chdir;
    std::vector<std::string> command;  // what each task runs (SLURM_ARRAY_TASK_ID set)
    std::vector<std::string> options;  // the user's own sbatch options (--partition=..., ...)
    bool wait = false;                 // return only once the job has ended (sbatch --wait)
};

// The job's id. Errors: Unavailable (no sbatch, or it refused: its message).
Result<std::string> submitSlurmJob(const SlurmSubmission& job);

// Which of `ids` (jobs, or array jobs as a whole) squeue still lists, pending or running.
Result<std::vector<std::string>> activeSlurmJobs(const std::vector<std::string>& ids);

// Returns once squeue lists none of `ids`, checking every second (not sbatch --wait, which
// checks at ever longer intervals: up to half a minute after the job has ended).
Status waitForSlurmJobs(const std::vector<std::string>& ids);

// The cluster's MaxArraySize (scontrol show config): array task indices must be below it.
// Slurm's default, 1001, where scontrol is missing or does not say.
int slurmMaxArraySize();

// Whether sbatch is on PATH.
bool haveSbatch();

}  // namespace microvol::cli
