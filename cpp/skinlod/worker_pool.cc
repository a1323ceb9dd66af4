#include "skinlod/worker_pool.hh"

#include <algorithm>
#include <chrono>
#include <system_error>

#if defined(__x86_64__) || defined(_M_X64)
#include <immintrin.h>
#define SKINLOD_CPU_RELAX() _mm_pause()
#else
#define SKINLOD_CPU_RELAX() std::this_thread::yield()
#endif

namespace skinlod {

namespace {
// How long an idle worker spins before it sleeps: a few collapses' worth of the decimation loop
// (one is 50-100 us), so that a busy loop rarely pays a wake-up.
constexpr auto kSpin = std::chrono::microseconds(200);
// Pauses before a waiting thread also yields its core between them (about 80 us, longer than a
// solve): on a machine shared with other work, the thread waited for may be the one waiting for
// this core. (Unloaded, subdiv2 to 10k faces: the same time; with one busy process beside it,
// subdiv1: 6.5 -> 6.1 s. Yielding after 20 us cost 8 % unloaded.)
constexpr int kPausesBeforeYield = 2048;

void wait_step(int spins) {
  if (spins < kPausesBeforeYield)
    SKINLOD_CPU_RELAX();
  else
    std::this_thread::yield();
}
}  // namespace

WorkerPool::WorkerPool(int threads) {
  for (int t = 1; t < threads; ++t) {
    try {
      workers_.emplace_back(&WorkerPool::worker_loop, this, t);
    } catch (const std::system_error&) {
      break;  // no more threads to be had: the ones started (and the caller) do the work
    }
  }
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  wake_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void WorkerPool::work(int thread) {
  try {
    for (int i; (i = next_.fetch_add(1, std::memory_order_relaxed)) < n_;) job_(thread, i);
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!error_) error_ = std::current_exception();
    next_.store(n_, std::memory_order_relaxed);  // the others stop claiming
  }
}

void WorkerPool::worker_loop(int thread) {
  unsigned seen = 0;
  for (;;) {
    unsigned now = generation_.load(std::memory_order_acquire);
    if (now == seen && !stop_.load(std::memory_order_relaxed)) {
      const auto until = std::chrono::steady_clock::now() + kSpin;
      for (int spins = 0; (now = generation_.load(std::memory_order_acquire)) == seen; ++spins) {
        if (stop_.load(std::memory_order_relaxed)) break;
        wait_step(spins);
        if ((spins & 63) == 63 && std::chrono::steady_clock::now() > until) {
          std::unique_lock<std::mutex> lock(mutex_);
          wake_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen || stop_.load(); });
          now = generation_.load(std::memory_order_acquire);
          break;
        }
      }
    }
    if (stop_.load()) return;
    seen = now;
    work(thread);
    busy_.fetch_sub(1, std::memory_order_release);
  }
}

void WorkerPool::start(int n, std::function<void(int, int)> job) {
  job_ = std::move(job);
  n_ = n;
  error_ = nullptr;
  next_.store(0, std::memory_order_relaxed);
  ran_ = n;
  stopped_ = false;
  started_ = true;
  if (workers_.empty() || n <= 0) return;  // finish() runs the items
  busy_.store(static_cast<int>(workers_.size()), std::memory_order_relaxed);
  {
    // Under the mutex, so that a worker about to sleep sees either the old generation and is woken,
    // or the new one and does not sleep.
    std::lock_guard<std::mutex> lock(mutex_);
    generation_.fetch_add(1, std::memory_order_release);
  }
  wake_.notify_all();
}

int WorkerPool::stop_claims() {
  if (!started_) return 0;
  if (stopped_) return ran_;
  stopped_ = true;
  // A claim after this one finds next_ >= n_ and stops; ran_ is the items claimed before.
  ran_ = std::min(next_.exchange(n_, std::memory_order_relaxed), n_);
  return ran_;
}

int WorkerPool::finish() {
  if (!started_) return 0;
  started_ = false;
  work(0);  // nothing left to claim after stop_claims()
  for (int spins = 0; busy_.load(std::memory_order_acquire) != 0; ++spins) wait_step(spins);
  if (error_) std::rethrow_exception(error_);
  return ran_;
}

}  // namespace skinlod
