#include "daemon/session/work_pool.h"

namespace microvol::daemon {

WorkPool::WorkPool(std::string name, int threads, std::size_t backlog)
    : name_(std::move(name)), jobs_(backlog) {
    for (int i = 0; i < std::max(1, threads); ++i) {
        threads_.emplace_back([this] {
            while (auto job = jobs_.pop()) {
                (*job)();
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
