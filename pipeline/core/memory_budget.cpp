#include "pipeline/core/memory_budget.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>

namespace microvol {

namespace {

namespace fs = std::filesystem;

std::uint64_t physicalMemoryBytes() {
    const long pages = ::sysconf(_SC_PHYS_PAGES);
    const long pageSize = ::sysconf(_SC_PAGESIZE);
    if (pages <= 0 || pageSize <= 0) {
        return 0;
    }
    return static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(pageSize);
}

// A limit file's value: a number of bytes; "max" (v2) or an absent, unreadable or other file:
// no limit.
std::optional<std::uint64_t> limitIn(const fs::path& file) {
    std::ifstream in(file);
    std::string text;
    if (!(in >> text)) {
        return std::nullopt;
    }
    std::uint64_t value = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size()) {
        return std::nullopt;
    }
    return value;
}

// `lowest` lowered to `limit`, where there is one.
void keepLowest(std::optional<std::uint64_t>& lowest, std::optional<std::uint64_t> limit) {
    if (limit) {
        lowest = std::min(lowest.value_or(*limit), *limit);
    }
}

// The lowest limit named `file` in the group at `group` (a path under `hierarchy`) and its
// ancestors up to the hierarchy's root: a group's own limit does not lift its parent's.
std::optional<std::uint64_t> lowestLimit(const fs::path& hierarchy, const std::string& group,
                                         const std::string& file) {
    std::optional<std::uint64_t> lowest;
    fs::path relative = fs::path(group).relative_path();
    while (true) {
        keepLowest(lowest, limitIn(hierarchy / relative / file));
        if (relative.empty()) {
            return lowest;
        }
        relative = relative.parent_path();
    }
}

// Whether a v1 line's controller list ("cpu,cpuacct") names `controller`.
bool namesController(const std::string& list, const std::string& controller) {
    std::stringstream in(list);
    std::string name;
    while (std::getline(in, name, ',')) {
        if (name == controller) {
            return true;
        }
    }
    return false;
}

// The control group's memory limit: /proc/self/cgroup's lines are "ID:CONTROLLERS:PATH"; the
// unified (v2) hierarchy is "0::PATH", mounted at the root (or its "unified" folder, beside v1
// hierarchies); a v1 memory controller's is mounted at root/memory.
std::optional<std::uint64_t> cgroupLimit(const fs::path& procSelfCgroup, const fs::path& root) {
    std::ifstream in(procSelfCgroup);
    std::string line;
    std::optional<std::uint64_t> lowest;
    while (std::getline(in, line)) {
        const auto first = line.find(':');
        const auto second = first == std::string::npos ? first : line.find(':', first + 1);
        if (second == std::string::npos) {
            continue;
        }
        const std::string controllers = line.substr(first + 1, second - first - 1);
        const std::string group = line.substr(second + 1);
        if (line.compare(0, first, "0") == 0 && controllers.empty()) {
            keepLowest(lowest, lowestLimit(root, group, "memory.max"));
            keepLowest(lowest, lowestLimit(root / "unified", group, "memory.max"));
        } else if (namesController(controllers, "memory")) {
            keepLowest(lowest, lowestLimit(root / "memory", group, "memory.limit_in_bytes"));
        }
    }
    return lowest;
}

}  // namespace

std::uint64_t availableMemoryBytes(const fs::path& procSelfCgroup, const fs::path& cgroupRoot) {
    const std::uint64_t physical = physicalMemoryBytes();
    const auto limit = cgroupLimit(procSelfCgroup, cgroupRoot);
    if (!limit) {
        return physical;
    }
    return physical == 0 ? *limit : std::min(physical, *limit);
}

std::uint64_t defaultVolumeMemoryBytes() {
    const std::uint64_t available = availableMemoryBytes();
    if (available == 0) {
        return 1ull << 30;  // not known: 1 GiB
    }
    return available / 4;
}

}  // namespace microvol
