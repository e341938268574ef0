#pragma once

// The default memory budget for volumes, shared by the daemon (microvold.yaml
// volume_memory_mbytes: 0) and the offline commands that bound what they hold (--max-memory 0).

#include <cstdint>
#include <filesystem>

namespace microvol {

// The memory this process may take: the machine's physical memory, or less where the process's
// control group sets a lower limit on it or on one of its ancestors (cgroup v2 memory.max, v1
// memory.limit_in_bytes: a Slurm job's --mem, a systemd unit's MemoryMax, a container's limit).
// `procSelfCgroup` and `cgroupRoot` are the kernel's files, given only by tests. 0 where neither
// can be told.
std::uint64_t availableMemoryBytes(
    const std::filesystem::path& procSelfCgroup = "/proc/self/cgroup",
    const std::filesystem::path& cgroupRoot = "/sys/fs/cgroup");

// A quarter of availableMemoryBytes() (1 GiB where it cannot be told).
std::uint64_t defaultVolumeMemoryBytes();

}  // namespace microvol
