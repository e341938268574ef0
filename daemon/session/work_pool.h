#pragma once

// A fixed set of threads running submitted jobs, with a bounded backlog: where gRPC handlers put
// work that blocks (renders, camera grabs, exports) instead of blocking gRPC's own threads, and
// what bounds the memory many concurrent clients can make the daemon hold. submit() refuses
// rather than queueing without limit; the caller answers RESOURCE_EXHAUSTED.

#include <cstddef>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "pipeline/core/bounded_queue.h"

namespace microvol::daemon {

class WorkPool {
  public:
    WorkPool(std::string name, int threads, std::size_t backlog);
    // Runs what is queued, then joins.
    ~WorkPool();
    WorkPool(const WorkPool&) = delete;
    WorkPool& operator=(const WorkPool&) = delete;

    // False when the backlog is full or the pool is stopping.
    bool submit(std::function<void()> job);
    const std::string& name() const { return name_; }

  private:
    std::string name_;
    BoundedQueue<std::function<void()>> jobs_;
    std::vector<std::thread> threads_;
};

}  // namespace microvol::daemon
