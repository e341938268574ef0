#include "daemon/cli/offline/slurm.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <thread>

#include <fmt/core.h>

extern char** environ;

namespace microvol::cli {

namespace {

struct Ran {
    int status = -1;
    std::string output;  // stdout and stderr together
};

// Runs `args` (args[0] looked up on PATH) and collects its output; no shell in between.
Result<Ran> run(const std::vector<std::string>& args) {
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) {
        return fail(ErrorCode::Unavailable, "{}: {}", args[0], std::strerror(errno));
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
    std::vector<char*> argv;
    for (const auto& arg : args) {
        argv.push_back(const_cast<char*>(arg.c_str()));
    }
    argv.push_back(nullptr);
    pid_t pid = 0;
    const int spawned = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(fds[1]);
    if (spawned != 0) {
        ::close(fds[0]);
        return fail(ErrorCode::Unavailable, "{}: cannot run: {}", args[0], std::strerror(spawned));
    }
    Ran ran;
    std::array<char, 4096> buffer{};
    for (;;) {
        const ssize_t n = ::read(fds[0], buffer.data(), buffer.size());
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n <= 0) {
            break;
        }
        ran.output.append(buffer.data(), static_cast<std::size_t>(n));
    }
    ::close(fds[0]);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    ran.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return ran;
}

std::string quoted(const std::string& word) {
    std::string out = "'";
    for (const char c : word) {
        out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    }
    return out + "'";
}

// "0-3,7,9-10": the indices (ascending) as sbatch's --array takes them, runs as ranges.
std::string arraySpec(const std::vector<int>& indices) {
    std::string spec;
    for (std::size_t k = 0; k < indices.size();) {
        std::size_t end = k;
        while (end + 1 < indices.size() && indices[end + 1] == indices[end] + 1) {
            ++end;
        }
        spec += (spec.empty() ? "" : ",") + std::to_string(indices[k]);
        if (end > k) {
            spec += "-" + std::to_string(indices[end]);
        }
        k = end + 1;
    }
    return spec;
}

}  // namespace

int slurmMaxArraySize() {
    constexpr int kSlurmDefault = 1001;
    auto ran = run({"scontrol", "show", "config"});
    if (!ran || ran->status != 0) {
        return kSlurmDefault;
    }
    // A line "MaxArraySize            = 1001".
    std::istringstream lines(ran->output);
    for (std::string line; std::getline(lines, line);) {
        if (line.rfind("MaxArraySize", 0) == 0) {
            const auto equals = line.find('=');
            const int value =
                equals == std::string::npos ? 0 : std::atoi(line.c_str() + equals + 1);
            return value > 0 ? value : kSlurmDefault;
        }
    }
    return kSlurmDefault;
}

bool haveSbatch() {
    auto ran = run({"sbatch", "--version"});
    return ran && ran->status == 0;
}

Result<std::string> submitSlurmJob(const SlurmSubmission& job) {
    std::vector<std::string> args{"sbatch", "--parsable", "--job-name=" + job.name,
                                  "--output=" + job.log.string(), "--chdir=" + job.chdir.string()};
    if (!job.array.empty()) {
        args.push_back("--array=" + arraySpec(job.array));
    }
    if (!job.afterOk.empty()) {
        std::string ids;
        for (const auto& id : job.afterOk) {
            ids += ":" + id;
        }
        // A job whose predecessor failed is cancelled, not left pending for ever.
        args.insert(args.end(), {"--dependency=afterok" + ids, "--kill-on-invalid-dep=yes"});
    }
    args.insert(args.end(), job.options.begin(), job.options.end());
    std::string wrapped = "exec";
    for (const auto& word : job.command) {
        wrapped += " " + quoted(word);
    }
    args.push_back("--wrap=" + wrapped);
    auto ran = run(args);
    if (!ran) {
        return tl::unexpected(ran.error());
    }
    // --parsable prints "id" or "id;cluster".
    const std::string id = ran->output.substr(0, ran->output.find_first_of(";\n"));
    if (ran->status != 0 || id.empty() || id.find_first_not_of("0123456789") != std::string::npos) {
        return fail(ErrorCode::Unavailable, "sbatch refused job {}: {}", job.name, ran->output);
    }
    return id;
}

Result<std::vector<std::string>> activeSlurmJobs(const std::vector<std::string>& ids) {
    if (ids.empty()) {
        return std::vector<std::string>{};
    }
    std::string list;
    for (const auto& id : ids) {
        list += (list.empty() ? "" : ",") + id;
    }
    // %F: the array job's id for each of its tasks, the job's own otherwise.
    auto ran = run({"squeue", "--noheader", "--format=%F", "--jobs=" + list});
    if (!ran) {
        return tl::unexpected(ran.error());
    }
    std::vector<std::string> active;
    std::istringstream lines(ran->output);
    for (std::string line; std::getline(lines, line);) {
        if (std::find(ids.begin(), ids.end(), line) != ids.end() &&
            std::find(active.begin(), active.end(), line) == active.end()) {
            active.push_back(line);
        }
    }
    // squeue fails for ids it no longer knows (purged after MinJobAge): they are not active.
    if (ran->status != 0 && ran->output.find("Invalid job id") == std::string::npos) {
        return fail(ErrorCode::Unavailable, "squeue: {}", ran->output);
    }
    return active;
}

Status waitForSlurmJobs(const std::vector<std::string>& ids) {
    for (;;) {
        auto active = activeSlurmJobs(ids);
        if (!active) {
            return tl::unexpected(active.error());
        }
        if (active->empty()) {
            return {};
        }
        std::this_thread::sleep_for(std::chrono::seconds(1));
    }
}

}  // namespace microvol::cli
