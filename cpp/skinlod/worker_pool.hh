// A few persistent threads that run one indexed job at a time together with the calling thread.
// The decimation loop hands them a handful of solves at a time (tens of microseconds of work), so
// starting threads per batch would cost more than the batch: idle workers spin for a short while
// before they sleep, which keeps the hand-over in the microseconds while the loop is busy and
// leaves the core free when it is not (batch runs put other processes on it).
#pragma once

#include <atomic>
#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace skinlod {

class WorkerPool {
 public:
  // `threads` in total, the caller's included (1: no worker thread, run() is a plain loop). Fewer
  // start when the system refuses more.
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Threads taking part in run(), the caller's included.
  int size() const { return static_cast<int>(workers_.size()) + 1; }

  // Calls job(thread, i) once for every i in [0, n), thread in [0, size()) (0: the caller); the
  // items are claimed one at a time, so a job must not depend on which thread runs it. Returns
  // when all are done and rethrows the first exception a job threw.
  void run(int n, std::function<void(int, int)> job) {
    start(n, std::move(job));
    finish();
  }
  // The same in two halves: start() hands the items to the worker threads and returns at once,
  // so that the caller can do other work alongside (reading only what the job reads, writing
  // nothing it reads); finish() claims the items still unclaimed, waits for the rest and rethrows.
  // Every start() needs its finish() before the next start() (SimplifyContext::begin_solve_ahead
  // sees to it for the decimation's batches); finish() without start() returns. stop_claims() in
  // between drops the items no thread has claimed yet and returns at once: items are claimed in
  // order, so the ones that run are [0, returned value); finish() then only waits for those.
  // finish() returns how many items ran.
  void start(int n, std::function<void(int, int)> job);
  int stop_claims();
  int finish();

 private:
  void work(int thread);
  void worker_loop(int thread);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<unsigned> generation_{0};  // one more per run()
  std::atomic<int> next_{0};             // the next item to claim
  std::atomic<int> busy_{0};             // workers still inside the current run()
  std::atomic<bool> stop_{false};
  std::function<void(int, int)> job_;
  int n_ = 0;
  int ran_ = 0;  // the items that run: n_, or fewer after stop_claims()
  bool started_ = false;
  bool stopped_ = false;  // stop_claims() called since start()
  std::exception_ptr error_;
};

}  // namespace skinlod
