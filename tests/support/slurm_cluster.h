#pragma once

// A real one-node Slurm cluster for a test, from Debian's slurm-wlm and munge: munged with a
// fresh key, slurmctld and slurmd on 127.0.0.1 (free ports, a temporary configuration and state
// directory), all stopped when the object goes. Jobs run as root on this machine (SlurmdUser
// root; no cgroups: proctrack/linuxproc, task/none), so it needs root and the binaries; where it
// cannot start, skipReason() says why.

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "tests/support/scratch.h"

extern char** environ;

namespace microvol::testing {

class SlurmCluster {
  public:
    // maxArraySize > 0: the cluster's MaxArraySize (array task indices below it), else Slurm's
    // default.
    explicit SlurmCluster(int maxArraySize = 0) : maxArraySize_(maxArraySize) {
        if (::geteuid() != 0) {
            skip_ = "slurmd must run as root to start jobs; this test runs as uid " +
                    std::to_string(::geteuid());
            return;
        }
        for (const char* tool : {"munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo"}) {
            if (runCommand(std::string("command -v ") + tool).exitCode != 0) {
                skip_ =
                    std::string(tool) +
                    " is missing (Debian's slurm-wlm and munge; scripts/setup.sh installs them)";
                return;
            }
        }
        // slurmd 22.05 initialises its cgroup plugin whatever the configuration says, and stops
        // ("cgroup filesystem not mounted") where there is none: a chroot without /sys, say.
        std::error_code noCgroups;
        if (std::filesystem::is_empty("/sys/fs/cgroup", noCgroups) || noCgroups) {
            skip_ =
                "slurmd needs a mounted cgroup filesystem and /sys/fs/cgroup is empty or missing";
            return;
        }
        char dir[] = "/tmp/mv-slurm-XXXXXX";  // short: munge's socket path must fit sun_path
        if (::mkdtemp(dir) == nullptr) {
            skip_ = "cannot make a temporary directory";
            return;
        }
        dir_ = dir;
        for (const char* sub : {"munge", "state", "spool"}) {
            std::filesystem::create_directories(dir_ / sub);
        }
        std::filesystem::permissions(dir_ / "munge", std::filesystem::perms::owner_all);
        writeKey();
        writeConfig();
        const std::string socket = (dir_ / "munge" / "socket").string();
        start({"munged", "--foreground", "--force", "--socket=" + socket,
               "--key-file=" + (dir_ / "munge.key").string(),
               "--log-file=" + (dir_ / "munged.log").string(),
               "--pid-file=" + (dir_ / "munge" / "pid").string(),
               "--seed-file=" + (dir_ / "munge" / "seed").string()},
              "munged.out");
        if (!waitFor([&] { return std::filesystem::exists(socket); })) {
            skip_ = "munged did not start: " + fileBytes(dir_ / "munged.log");
            return;
        }
        start({"slurmctld", "-D", "-i", "-f", conf()}, "slurmctld.out");
        start({"slurmd", "-D", "-N", "localhost", "-f", conf()}, "slurmd.out");
        ready_ = waitFor([&] {
            return runCommand(prefix() + "sinfo --noheader --format=%t").output == "idle\n";
        });
    }

    ~SlurmCluster() {
        // The reverse order: slurmd, slurmctld, munged.
        for (auto pid = pids_.rbegin(); pid != pids_.rend(); ++pid) {
            ::kill(*pid, SIGTERM);
            const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
            int status = 0;
            while (::waitpid(*pid, &status, WNOHANG) == 0) {
                if (std::chrono::steady_clock::now() > deadline) {
                    ::kill(*pid, SIGKILL);
                    ::waitpid(*pid, &status, 0);
                    break;
                }
                std::this_thread::sleep_for(std::chrono::milliseconds(50));
            }
        }
        if (!dir_.empty()) {
            std::error_code ignored;
            std::filesystem::remove_all(dir_, ignored);
        }
    }
    SlurmCluster(const SlurmCluster&) = delete;
    SlurmCluster& operator=(const SlurmCluster&) = delete;

    const std::string& skipReason() const { return skip_; }
    bool ready() const { return skip_.empty() && ready_; }
    // "SLURM_CONF=... ": put before a command to point it (and its jobs) at this cluster.
    std::string prefix() const { return "SLURM_CONF='" + conf() + "' "; }
    // The daemons' logs, for a failure message.
    std::string logs() const {
        return fileBytes(dir_ / "slurmctld.log") + fileBytes(dir_ / "slurmd.log") +
               fileBytes(dir_ / "slurmctld.out") + fileBytes(dir_ / "slurmd.out");
    }

    // The configuration file: SLURM_CONF for commands (and their jobs) on this cluster.
    std::string conf() const { return (dir_ / "slurm.conf").string(); }

  private:
    void writeKey() {
        std::random_device random;
        std::string key(1024, '\0');
        for (auto& c : key) {
            c = static_cast<char>(random());
        }
        std::ofstream(dir_ / "munge.key", std::ios::binary) << key;
        std::filesystem::permissions(dir_ / "munge.key", std::filesystem::perms::owner_read |
                                                             std::filesystem::perms::owner_write);
    }

    static int freePort() {
        const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in address{};
        address.sin_family = AF_INET;
        address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        socklen_t length = sizeof(address);
        ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address));
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
        ::close(fd);
        return ntohs(address.sin_port);
    }

    void writeConfig() const {
        const auto d = dir_.string();
        std::ofstream(dir_ / "slurm.conf") << fmt::format(
            "ClusterName=microvoltest\n"
            "SlurmctldHost=localhost(127.0.0.1)\n"
            "SlurmctldPort={}\nSlurmdPort={}\n"
            "SlurmUser=root\nSlurmdUser=root\n"
            "AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={}/munge/socket\n"
            "StateSaveLocation={}/state\nSlurmdSpoolDir={}/spool\n"
            "SlurmctldPidFile={}/slurmctld.pid\nSlurmdPidFile={}/slurmd.pid\n"
            "SlurmctldLogFile={}/slurmctld.log\nSlurmdLogFile={}/slurmd.log\n"
            "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n"
            "SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\n"
            // Dependent jobs start within a second of their predecessors, not a minute.
            "SchedulerType=sched/builtin\nSchedulerParameters=sched_interval=1\n"
            "JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n"
            "MpiDefault=none\nReturnToService=2\nSlurmdParameters=config_overrides\n{}"
            "NodeName=localhost NodeAddr=127.0.0.1 CPUs={} State=UNKNOWN\n"
            "PartitionName=batch Nodes=localhost Default=YES MaxTime=INFINITE State=UP\n",
            freePort(), freePort(), d, d, d, d, d, d, d,
            maxArraySize_ > 0 ? fmt::format("MaxArraySize={}\n", maxArraySize_) : "",
            std::max(1u, std::thread::hardware_concurrency()));
    }

    void start(const std::vector<std::string>& args, const std::string& log) {
        posix_spawn_file_actions_t actions;
        posix_spawn_file_actions_init(&actions);
        const std::string out = (dir_ / log).string();
        posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out.c_str(),
                                         O_WRONLY | O_CREAT | O_TRUNC, 0644);
        posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
        std::vector<char*> argv;
        for (const auto& arg : args) {
            argv.push_back(const_cast<char*>(arg.c_str()));
        }
        argv.push_back(nullptr);
        pid_t pid = 0;
        if (posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ) == 0) {
            pids_.push_back(pid);
        }
        posix_spawn_file_actions_destroy(&actions);
    }

    // Checks `condition` every 100 ms for up to 30 s.
    template <typename Condition>
    static bool waitFor(Condition condition) {
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
        while (!condition()) {
            if (std::chrono::steady_clock::now() > deadline) {
                return false;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        return true;
    }

    int maxArraySize_ = 0;
    std::filesystem::path dir_;
    std::vector<pid_t> pids_;
    std::string skip_;
    bool ready_ = false;
};

}  // namespace microvol::testing
