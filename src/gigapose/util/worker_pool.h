#pragma once

// A fixed set of worker threads that run batches of tasks side by side (inter-op parallelism). The networks
// (nn/gigapose_networks.h) give each worker one LibTorch intra-op thread through the init function: their
// small forwards do not get faster with more intra-op threads, but two of them on two workers take the time of
// one (docs/BENCHMARKS.md "Session 18").

#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace gigapose {

class WorkerPool {
 public:
  // Starts `num_workers` (>= 1) threads; each calls `init` once, on itself, before its first task.
  explicit WorkerPool(int num_workers, std::function<void()> init = nullptr);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int size() const { return static_cast<int>(threads_.size()); }
  // Runs every task on the workers (each task on one worker; up to size() at a time) and returns when all have
  // finished. Rethrows the exception of the first task (in the order given) that threw. Not reentrant: a task
  // must not call Run on the same pool. Calls from several threads are served one after the other.
  void Run(const std::vector<std::function<void()>>& tasks);
  // True on one of this pool's threads (a task can tell that it runs on a worker).
  bool IsWorkerThread() const;

 private:
  void Work(const std::function<void()>& init);

  std::vector<std::thread> threads_;
  std::mutex run_mutex_;  // one Run at a time
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::vector<std::function<void()>>* tasks_ = nullptr;
  std::vector<std::exception_ptr> errors_;
  size_t next_ = 0, finished_ = 0;
  bool stop_ = false;
};

}  // namespace gigapose
