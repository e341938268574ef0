#include "daemon/session/work_pool.h"

#include "pipeline/core/logging.h"

namespace microvol::daemon {

WorkPool::WorkPool(std::string name, int threads, std::size_t backlog)
    : name_(std::move(name)), jobs_(backlog) {
    for (int i = 0; i < std::max(1, threads); ++i) {
        threads_.emplace_back([this] {
            while (auto job = jobs_.pop()) {
                // Last resort: jobs handle their own errors (runOnPool maps exceptions to
                // INTERNAL); one that still throws must not take the daemon down.
                try {
                    (*job)();
                } catch (const std::exception& e) {
                    log::get("pool")->error("{}: a job threw: {}", name_, e.what());
                } catch (...) {
                    log::get("pool")->error("{}: a job threw a non-standard exception", name_);
                }
            }
        });
    }
}

WorkPool::~WorkPool() {
    jobs_.close();
    for (auto& thread : threads_) {
        thread.join();
    }
}

bool WorkPool::submit(std::function<void()> job) {
    return jobs_.push(std::move(job));
}

}  // namespace microvol::daemon
