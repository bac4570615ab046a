#include "gigapose/util/worker_pool.h"

#include "gigapose/util/check.h"

namespace gigapose {
namespace {
thread_local const WorkerPool* current_pool = nullptr;  // the pool whose worker this thread is
}  // namespace

WorkerPool::WorkerPool(int num_workers, std::function<void()> init) {
  GP_CHECK(num_workers >= 1) << "a worker pool needs at least one worker, got " << num_workers;
  for (int i = 0; i < num_workers; ++i) threads_.emplace_back([this, init] { Work(init); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (std::thread& thread : threads_) thread.join();
}

bool WorkerPool::IsWorkerThread() const { return current_pool == this; }

void WorkerPool::Run(const std::vector<std::function<void()>>& tasks) {
  if (tasks.empty()) return;
  GP_CHECK(!IsWorkerThread()) << "WorkerPool::Run called from one of its own tasks";
  std::lock_guard<std::mutex> run_lock(run_mutex_);
  std::unique_lock<std::mutex> lock(mutex_);
  tasks_ = &tasks;
  errors_.assign(tasks.size(), nullptr);
  next_ = 0;
  finished_ = 0;
  wake_.notify_all();
  done_.wait(lock, [&] { return finished_ == tasks.size(); });
  tasks_ = nullptr;
  for (const std::exception_ptr& error : errors_) {
    if (error) std::rethrow_exception(error);
  }
}

void WorkerPool::Work(const std::function<void()>& init) {
  current_pool = this;
  if (init) init();
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [&] { return stop_ || (tasks_ != nullptr && next_ < tasks_->size()); });
    if (stop_) return;
    const size_t i = next_++;
    const std::function<void()>& task = (*tasks_)[i];
    lock.unlock();
    std::exception_ptr error;
    try {
      task();
    } catch (...) {
      error = std::current_exception();
    }
    lock.lock();
    errors_[i] = error;
    if (++finished_ == tasks_->size()) done_.notify_all();
  }
}

}  // namespace gigapose
