#include "pipeline/core/bounded_queue.h"

#include <chrono>
#include <numeric>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace microvol {
namespace {

using std::chrono::milliseconds;

TEST(BoundedQueue, RejectNewestKeepsQueuedItemsAndCountsTheDrop) {
    BoundedQueue<int> q(2, OverflowPolicy::RejectNewest);
    EXPECT_TRUE(q.push(1));
    EXPECT_TRUE(q.push(2));
    EXPECT_FALSE(q.push(3));
    EXPECT_EQ(q.counters().dropped, 1u);
    EXPECT_EQ(q.tryPop(), 1);
    EXPECT_EQ(q.tryPop(), 2);
    EXPECT_EQ(q.tryPop(), std::nullopt);
    EXPECT_EQ(q.counters().pushed, 2u);
    EXPECT_EQ(q.counters().popped, 2u);
}

TEST(BoundedQueue, DropOldestEvictsAndCounts) {
    BoundedQueue<int> q(2, OverflowPolicy::DropOldest);
    q.push(1);
    q.push(2);
    EXPECT_TRUE(q.push(3));
    EXPECT_EQ(q.counters().dropped, 1u);
    EXPECT_EQ(q.size(), 2u);
    EXPECT_EQ(q.tryPop(), 2);
    EXPECT_EQ(q.tryPop(), 3);
}

TEST(BoundedQueue, PopTimesOutWhenEmpty) {
    BoundedQueue<int> q(1);
    EXPECT_EQ(q.pop(milliseconds(0)), std::nullopt);
}

TEST(BoundedQueue, CloseDrainsThenEndsAndRefusesPushes) {
    BoundedQueue<int> q(4);
    q.push(7);
    q.close();
    EXPECT_FALSE(q.push(8));
    EXPECT_EQ(q.pop(), 7);
    EXPECT_EQ(q.pop(), std::nullopt);  // returns at once: closed and drained
}

TEST(BoundedQueue, CloseWakesABlockedConsumer) {
    BoundedQueue<int> q(1);
    std::optional<int> got = 1;
    std::thread consumer([&] { got = q.pop(); });
    q.close();
    consumer.join();
    EXPECT_EQ(got, std::nullopt);
}

// Every item pushed is either popped exactly once or counted as dropped, across threads.
TEST(BoundedQueue, ConcurrentProducersAndConsumersLoseNothingUncounted) {
    constexpr int kProducers = 4;
    constexpr int kPerProducer = 5000;
    BoundedQueue<int> q(16, OverflowPolicy::RejectNewest);
    std::vector<long long> consumedSums(2, 0);
    std::vector<std::thread> consumers;
    for (std::size_t c = 0; c < consumedSums.size(); ++c) {
        consumers.emplace_back([&, c] {
            while (auto item = q.pop()) {
                consumedSums[c] += *item;
            }
        });
    }
    std::vector<long long> acceptedSums(kProducers, 0);
    std::vector<std::thread> producers;
    for (int p = 0; p < kProducers; ++p) {
        producers.emplace_back([&, p] {
            for (int i = 1; i <= kPerProducer; ++i) {
                if (q.push(i)) {
                    acceptedSums[static_cast<std::size_t>(p)] += i;
                }
            }
        });
    }
    for (auto& t : producers) {
        t.join();
    }
    q.close();
    for (auto& t : consumers) {
        t.join();
    }
    const auto counters = q.counters();
    EXPECT_EQ(counters.pushed + counters.dropped,
              static_cast<std::uint64_t>(kProducers * kPerProducer));
    EXPECT_EQ(counters.popped, counters.pushed);
    EXPECT_EQ(std::accumulate(consumedSums.begin(), consumedSums.end(), 0LL),
              std::accumulate(acceptedSums.begin(), acceptedSums.end(), 0LL));
}

}  // namespace
}  // namespace microvol
