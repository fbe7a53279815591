// "No allocation inside a step": counts global operator new calls during DeepSea steps.
#include <doctest/doctest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "scenes/deepsea/deepsea.hpp"

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}

using namespace ige;

TEST_CASE("a DeepSea step allocates nothing, on 1 or 2 threads, both variants") {
  for (auto variant : {deepsea::Variant::kPaper, deepsea::Variant::kBsuite})
    for (int threads : {1, 2}) {
      CAPTURE(threads);
      Executor exec(threads);
      deepsea::Config c;
      c.variant = variant;
      c.size = 16;
      deepsea::DeepSeaEnv env(c, 4096, exec);
      env.reset(1);
      std::vector<int32_t> a(4096, 1);
      for (int s = 0; s < 50; ++s) env.step(a);  // warm-up: TBB builds its pools here
      long before = g_allocations.load();
      for (int s = 0; s < 200; ++s) {
        a[static_cast<size_t>(s) % a.size()] ^= 1;
        env.step(a);
      }
#if defined(__SANITIZE_THREAD__)
      // Under TSan the executor starts std::threads per parallel_for (see engine/executor.cpp).
      if (threads == 1) CHECK(g_allocations.load() - before == 0);
#else
      CHECK(g_allocations.load() - before == 0);
#endif
      auto* probe = new std::vector<int>(8);  // the counter does count
      CHECK(g_allocations.load() - before >= 1);
      delete probe;
    }
}
