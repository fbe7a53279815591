#include "engine/executor.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

#include "engine/error.hpp"

namespace ige {

struct Executor::Arena {
  explicit Arena(int threads) : arena(threads) {}
  tbb::task_arena arena;
};

Executor::Executor(int threads) : threads_(threads), arena_(std::make_unique<Arena>(threads)) {
  IGE_ASSERT(threads >= 1, "an executor needs at least one thread");
}

Executor::~Executor() = default;

#if defined(__SANITIZE_THREAD__)
// ThreadSanitizer cannot see the synchronisation inside libtbb (not built with TSan), so under
// TSan the same static partition runs on plain std::threads, whose start and join it does see:
// races between chunks of our own code are still found, TBB's internals raise no false ones.
void Executor::parallel_for(int n, int grain, const std::function<void(int, int)>& fn,
                            bool balance) {
  if (n <= 0) return;
  grain = std::max(grain, 1);
  if (balance && threads_ > 1 && n > grain) {
    std::atomic<int> next{0};
    auto worker = [&] {
      for (int b; (b = next.fetch_add(grain)) < n;) fn(b, std::min(n, b + grain));
    };
    std::vector<std::thread> workers;
    for (int t = 1; t < threads_; ++t) workers.emplace_back(worker);
    worker();
    for (auto& w : workers) w.join();
    return;
  }
  int chunks = std::min(threads_, (n + grain - 1) / grain);
  if (chunks <= 1) {
    fn(0, n);
    return;
  }
  auto lo = [&](int c) { return static_cast<int>(static_cast<int64_t>(n) * c / chunks); };
  std::vector<std::thread> workers;
  for (int c = 1; c < chunks; ++c) workers.emplace_back([&, c] { fn(lo(c), lo(c + 1)); });
  fn(lo(0), lo(1));
  for (auto& w : workers) w.join();
}

void Executor::run(const std::function<void()>& fn) {
  fn();
}
#else
void Executor::parallel_for(int n, int grain, const std::function<void(int, int)>& fn,
                            bool balance) {
  if (n <= 0) return;
  if (grain < 1) grain = 1;
  if (threads_ == 1 || n <= grain) {
    fn(0, n);
    return;
  }
  if (balance) {
    arena_->arena.execute([&] {
      tbb::parallel_for(
          tbb::blocked_range<int>(0, n, static_cast<size_t>(grain)),
          [&](const tbb::blocked_range<int>& r) { fn(r.begin(), r.end()); },
          tbb::simple_partitioner());
    });
    return;
  }
  arena_->arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<int>(0, n, static_cast<size_t>(grain)),
        [&](const tbb::blocked_range<int>& r) { fn(r.begin(), r.end()); },
        tbb::static_partitioner());
  });
}

void Executor::run(const std::function<void()>& fn) {
  arena_->arena.execute(fn);
}
#endif

}  // namespace ige
