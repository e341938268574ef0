#pragma once

// A bounded multi-producer/multi-consumer FIFO that never blocks its producers: when it is full,
// a push either rejects the new item or evicts the oldest one, and every such loss is counted.
// Camera drivers push from their delivery thread; workers pop on their own threads. All members
// are thread-safe.

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <utility>

namespace microvol {

enum class OverflowPolicy {
    RejectNewest,  // keep what is queued, drop the item being pushed (acquisition: keep order)
    DropOldest,    // evict the oldest item to make room (live preview: keep the latest)
};

struct QueueCounters {
    std::uint64_t pushed = 0;   // items accepted into the queue
    std::uint64_t popped = 0;   // items handed to consumers
    std::uint64_t dropped = 0;  // items lost to overflow, by either policy
};

template <typename T>
class BoundedQueue {
  public:
    // capacity must be >= 1.
    explicit BoundedQueue(std::size_t capacity,
                          OverflowPolicy policy = OverflowPolicy::RejectNewest)
        : capacity_(capacity < 1 ? 1 : capacity), policy_(policy) {}

    // Returns false when the item was not queued: the queue is closed, or it is full under
    // RejectNewest. Under DropOldest a full queue accepts the item and evicts the oldest one.
    bool push(T item) {
        {
            std::lock_guard lock(mutex_);
            if (closed_) {
                return false;
            }
            if (items_.size() >= capacity_) {
                ++counters_.dropped;
                if (policy_ == OverflowPolicy::RejectNewest) {
                    return false;
                }
                items_.pop_front();
            }
            items_.push_back(std::move(item));
            ++counters_.pushed;
        }
        ready_.notify_one();
        return true;
    }

    // Waits up to `timeout` for an item. Returns nullopt on timeout, or once the queue is closed
    // and drained.
    template <typename Rep, typename Period>
    std::optional<T> pop(std::chrono::duration<Rep, Period> timeout) {
        std::unique_lock lock(mutex_);
        if (!ready_.wait_for(lock, timeout, [this] { return !items_.empty() || closed_; })) {
            return std::nullopt;
        }
        return takeFrontLocked();
    }

    // Waits until an item arrives or the queue is closed and drained (then nullopt).
    std::optional<T> pop() {
        std::unique_lock lock(mutex_);
        ready_.wait(lock, [this] { return !items_.empty() || closed_; });
        return takeFrontLocked();
    }

    // Returns an item if one is queued, without waiting.
    std::optional<T> tryPop() {
        std::lock_guard lock(mutex_);
        return takeFrontLocked();
    }

    // After close, pushes fail and pops drain what is left, then return nullopt at once.
    void close() {
        {
            std::lock_guard lock(mutex_);
            closed_ = true;
        }
        ready_.notify_all();
    }

    std::size_t size() const {
        std::lock_guard lock(mutex_);
        return items_.size();
    }
    std::size_t capacity() const { return capacity_; }
    QueueCounters counters() const {
        std::lock_guard lock(mutex_);
        return counters_;
    }

  private:
    std::optional<T> takeFrontLocked() {
        if (items_.empty()) {
            return std::nullopt;
        }
        std::optional<T> item(std::move(items_.front()));
        items_.pop_front();
        ++counters_.popped;
        return item;
    }

    const std::size_t capacity_;
    const OverflowPolicy policy_;
    mutable std::mutex mutex_;
    std::condition_variable ready_;
    std::deque<T> items_;
    QueueCounters counters_;
    bool closed_ = false;
};

}  // namespace microvol
