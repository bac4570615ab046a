#include "gigapose/util/worker_pool.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include <gtest/gtest.h>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

TEST(WorkerPool, RunsEveryTaskOnItsWorkersAfterTheirInit) {
  std::mutex mutex;
  std::set<std::thread::id> initialised, ran_on;
  WorkerPool pool(2, [&] {
    std::lock_guard<std::mutex> lock(mutex);
    initialised.insert(std::this_thread::get_id());
  });
  EXPECT_EQ(pool.size(), 2);
  EXPECT_FALSE(pool.IsWorkerThread());
  std::vector<int> done(7, 0);
  std::vector<std::function<void()>> tasks;
  for (int i = 0; i < 7; ++i) {
    tasks.push_back([&, i] {
      EXPECT_TRUE(pool.IsWorkerThread());
      std::lock_guard<std::mutex> lock(mutex);
      ran_on.insert(std::this_thread::get_id());
      EXPECT_TRUE(initialised.count(std::this_thread::get_id()));
      ++done[i];
    });
  }
  pool.Run(tasks);
  pool.Run(tasks);
  for (int d : done) EXPECT_EQ(d, 2);
  EXPECT_FALSE(ran_on.count(std::this_thread::get_id()));
  EXPECT_LE(ran_on.size(), 2u);
}

TEST(WorkerPool, RunsTasksSideBySide) {
  // Two tasks that each wait for the other to start can only finish if they run at the same time.
  WorkerPool pool(2);
  std::mutex mutex;
  std::condition_variable cv;
  int started = 0;
  auto meet = [&] {
    std::unique_lock<std::mutex> lock(mutex);
    ++started;
    cv.notify_all();
    ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(20), [&] { return started == 2; }));
  };
  pool.Run({meet, meet});
  EXPECT_EQ(started, 2);
}

TEST(WorkerPool, RethrowsTheFirstFailingTaskAfterAllFinish) {
  WorkerPool pool(2);
  std::atomic<int> finished{0};
  const auto fine = [&] { ++finished; };
  const auto first = [] { throw std::runtime_error("first"); };
  const auto second = [] { throw std::runtime_error("second"); };
  try {
    pool.Run({fine, first, fine, second, fine});
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "first");
  }
  EXPECT_EQ(finished.load(), 3);
  pool.Run({fine});  // still usable
  EXPECT_EQ(finished.load(), 4);
}

TEST(WorkerPool, RefusesRunFromItsOwnTaskAndAnEmptyPool) {
  WorkerPool pool(1);
  EXPECT_THROW(pool.Run({[&] { pool.Run({[] {}}); }}), Error);
  EXPECT_THROW(WorkerPool(0), Error);
}

}  // namespace
}  // namespace gigapose
