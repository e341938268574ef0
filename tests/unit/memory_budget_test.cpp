// availableMemoryBytes: the control group's memory limit, v2 or v1, lowers the machine's.
// These tests give it a stand-in for /proc/self/cgroup and /sys/fs/cgroup (files in a scratch
// folder, laid out as the kernel's are), since the test cannot choose the kernel's cgroup
// version or its own group; CliTest.TheDefaultBudgetIsTheControlGroupsLimit runs a real one.

#include "pipeline/core/memory_budget.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/scratch.h"

namespace microvol {
namespace {

namespace fs = std::filesystem;

constexpr std::uint64_t kGiB = 1ull << 30;

std::uint64_t physical() {
    return static_cast<std::uint64_t>(::sysconf(_SC_PHYS_PAGES)) *
           static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
}

void write(const fs::path& file, const std::string& text) {
    fs::create_directories(file.parent_path());
    std::ofstream(file) << text;
}

// Purpose: the lowest limit along the process's group and its ancestors is taken, in the
// unified hierarchy (at the root, or in "unified" beside v1 ones) and in a v1 memory
// hierarchy; "max", v1's huge "unlimited" value, an unreadable value or no files at all leave
// the machine's memory. Example failure: only the group's own file read (a parent's limit
// ignored), "max" parsed as 0, or the v1 line missed because it names several controllers.
TEST(MemoryBudget, TheLowestControlGroupLimitBoundsTheMachinesMemory) {
    testing::ScratchDir dir("microvol-memory");
    const fs::path root = dir.path() / "sys-fs-cgroup";
    const fs::path self = dir.path() / "proc-self-cgroup";
    ASSERT_GT(physical(), 2 * kGiB) << "the cases below need a machine with more than 2 GiB";

    // v2: the job's group says max; its parent 1 GiB.
    write(self, "0::/slurm/job_7\n");
    write(root / "slurm/job_7/memory.max", "max\n");
    write(root / "slurm/memory.max", std::to_string(kGiB) + "\n");
    EXPECT_EQ(availableMemoryBytes(self, root), kGiB);
    // The group's own limit lower than its parent's.
    write(root / "slurm/job_7/memory.max", std::to_string(kGiB / 2) + "\n");
    EXPECT_EQ(availableMemoryBytes(self, root), kGiB / 2);

    // v1 beside a unified hierarchy with no limit: the memory controller's line.
    fs::remove_all(root);
    write(self, "5:cpu,cpuacct:/a\n4:memory:/a/b\n0::/a/b\n");
    write(root / "memory/memory.limit_in_bytes", "9223372036854771712\n");
    write(root / "memory/a/b/memory.limit_in_bytes", std::to_string(3 * kGiB / 2) + "\n");
    write(root / "unified/a/b/memory.max", "max\n");
    EXPECT_EQ(availableMemoryBytes(self, root), 3 * kGiB / 2);
    // v1 with the memory controller shared with another on one line.
    write(self, "4:memory,hugetlb:/a/b\n");
    EXPECT_EQ(availableMemoryBytes(self, root), 3 * kGiB / 2);

    // No limit anywhere: the machine's.
    write(root / "memory/a/b/memory.limit_in_bytes", "9223372036854771712\n");
    EXPECT_EQ(availableMemoryBytes(self, root), physical());
    write(root / "memory/a/b/memory.limit_in_bytes", "garbage\n");
    EXPECT_EQ(availableMemoryBytes(self, root), physical());
    EXPECT_EQ(availableMemoryBytes(dir.path() / "absent", dir.path() / "absent-root"), physical());
}

}  // namespace
}  // namespace microvol
