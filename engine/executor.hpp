#pragma once
/// The thread pool every layer shares: a TBB task arena of a fixed size (plain std::threads with
/// the same static partition under ThreadSanitizer, which cannot see inside libtbb). Work is split
/// over index ranges; results must never depend on how ranges fall on threads (per-env RNG, ordered
/// sums).
#include <functional>
#include <memory>

namespace ige {

class Executor {
 public:
  /// `threads` >= 1 worker threads (the calling thread is one of them).
  explicit Executor(int threads);
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  int threads() const { return threads_; }

  /// Calls fn(begin, end) over [0, n) in chunks of at least `grain`, split evenly over the
  /// threads (static partition: one chunk per thread when n is large), and waits for all.
  /// `balance`: chunks of exactly `grain` handed to threads as they free up (for work of uneven
  /// cost per index); which thread runs an index never changes what fn computes for it.
  void parallel_for(int n, int grain, const std::function<void(int, int)>& fn,
                    bool balance = false);
  /// Runs fn inside the arena (so nested TBB calls use this executor's threads).
  void run(const std::function<void()>& fn);

 private:
  int threads_;
  struct Arena;  // the TBB task arena, kept out of this header
  std::unique_ptr<Arena> arena_;
};

}  // namespace ige
