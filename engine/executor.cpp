#include "engine/executor.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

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

void Executor::parallel_for(int n, int grain, const std::function<void(int, int)>& fn) {
  if (n <= 0) return;
  if (grain < 1) grain = 1;
  if (threads_ == 1 || n <= grain) {
    fn(0, n);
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

}  // namespace ige
