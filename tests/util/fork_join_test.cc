// ForkJoinPool: every chunk runs exactly once per Run, on the caller (participant 0) or a pool
// thread, one chunk at a time per participant; Run returns only after every chunk is done, over
// many Runs of varying size, and a pool of size 1 runs everything inline.
#include "core/util/fork_join.h"

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "gtest/gtest.h"

namespace tdbn {
namespace {

TEST(ForkJoinPoolTest, SizeOneRunsEveryChunkInlineOnTheCaller) {
  ForkJoinPool pool(1);
  EXPECT_EQ(pool.size(), 1);
  const std::thread::id caller = std::this_thread::get_id();
  std::vector<int> ran;
  pool.Run(4, [&](int chunk, int participant) {
    EXPECT_EQ(participant, 0);
    EXPECT_EQ(std::this_thread::get_id(), caller);
    ran.push_back(chunk);
  });
  EXPECT_EQ(ran, (std::vector<int>{0, 1, 2, 3}));
}

TEST(ForkJoinPoolTest, ParticipantZeroIsTheCallerAndOthersArePoolThreads) {
  ForkJoinPool pool(3);
  EXPECT_EQ(pool.size(), 3);
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> wrong{0};
  // Chunks that wait a little, so that the pool threads get some of them.
  std::vector<std::atomic<int>> by_participant(3);
  for (int run = 0; run < 20; ++run) {
    pool.Run(12, [&](int, int participant) {
      if ((participant == 0) != (std::this_thread::get_id() == caller)) ++wrong;
      ++by_participant[participant];
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    });
  }
  EXPECT_EQ(wrong.load(), 0);
  EXPECT_EQ(by_participant[0] + by_participant[1] + by_participant[2], 240);
  EXPECT_GT(by_participant[0].load(), 0);
  EXPECT_GT(by_participant[1].load() + by_participant[2].load(), 0);  // the pool did help
}

TEST(ForkJoinPoolTest, EveryChunkOnceAndNoParticipantRunsTwoAtATime) {
  ForkJoinPool pool(4);
  for (int run = 0; run < 2000; ++run) {
    const int chunks = run % 37;  // 0..36: none, fewer and more chunks than participants
    std::vector<std::atomic<int>> calls(chunks);
    std::atomic<int> inside[4] = {0, 0, 0, 0};
    std::atomic<int> overlapped{0};
    pool.Run(chunks, [&](int chunk, int participant) {
      if (inside[participant].fetch_add(1) != 0) ++overlapped;
      if (chunk % 7 == 0) std::this_thread::yield();  // stragglers must be waited for
      ++calls[chunk];
      inside[participant].fetch_sub(1);
    });
    ASSERT_EQ(overlapped.load(), 0) << "run " << run;
    for (int c = 0; c < chunks; ++c)
      ASSERT_EQ(calls[c].load(), 1) << "run " << run << " chunk " << c;
  }
}

TEST(ForkJoinPoolTest, ResultsWrittenByChunksAreVisibleWhenRunReturns) {
  ForkJoinPool pool(2);
  std::vector<int64_t> out(1000);
  for (int run = 1; run <= 50; ++run) {
    pool.Run(100, [&](int chunk, int) {
      for (int i = chunk * 10; i < chunk * 10 + 10; ++i) out[i] = static_cast<int64_t>(i) * run;
    });
    int64_t sum = 0;
    for (int64_t v : out) sum += v;
    ASSERT_EQ(sum, int64_t{999} * 1000 / 2 * run);
  }
}

TEST(ForkJoinPoolTest, DestroysIdleAndNeverUsedPoolsPromptly) {
  { ForkJoinPool never_used(8); }
  ForkJoinPool used(2);
  std::atomic<int> sum{0};
  used.Run(2, [&](int chunk, int) { sum += chunk + 1; });
  EXPECT_EQ(sum.load(), 3);
}

}  // namespace
}  // namespace tdbn
