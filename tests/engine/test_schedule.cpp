#include <doctest/doctest.h>

#include <atomic>
#include <utility>
#include <vector>

#include "engine/executor.hpp"
#include "engine/schedule.hpp"
#include "engine/world.hpp"

namespace {
struct A {
  int32_t v = 0;
};
struct B {
  int32_t v = 0;
};
struct C {
  int32_t v = 0;
};
}  // namespace

using namespace ige;

TEST_CASE("systems that conflict go to later stages; readers of the same data share one") {
  Schedule s;
  auto nop = [](int, int) {};
  s.add({.name = "writeA", .reads = {}, .writes = ids<A>(), .fn = nop});
  s.add({.name = "readA_writeB", .reads = ids<A>(), .writes = ids<B>(), .fn = nop});
  s.add({.name = "readA_writeC", .reads = ids<A>(), .writes = ids<C>(), .fn = nop});
  s.add({.name = "readB_readC", .reads = ids<B, C>(), .writes = {}, .fn = nop});
  s.add({.name = "writeA_again", .reads = {}, .writes = ids<A>(), .fn = nop});
  const auto& st = s.stages();
  REQUIRE(st.size() == 3);
  CHECK(st[0] == std::vector<int>{0});
  CHECK(st[1] == std::vector<int>{1, 2});  // both only read A: side by side
  CHECK(st[2] == std::vector<int>{3, 4});  // 4 writes A, read by 1 and 2 (stage 1)
  CHECK(conflicts(s.systems()[0], s.systems()[4]));
  CHECK_FALSE(conflicts(s.systems()[1], s.systems()[2]));
}

namespace {
// A chain a -> b -> c over per-env columns; the result depends on running them in order.
uint64_t run_chain(int threads, bool fusion, int envs) {
  World w(envs);
  TableId t = w.create_table<A, B, C>("t", 1);
  Schedule s;
  s.set_fusion(fusion);
  s.add({.name = "a", .reads = {}, .writes = ids<A>(), .fn = [&](int b, int e) {
           auto a = w.column<A>(t);
           for (int i = b; i < e; ++i)
             a[i].v = static_cast<int32_t>(static_cast<uint32_t>(a[i].v) * 3u +
                                           static_cast<uint32_t>(i));
         }});
  s.add({.name = "b", .reads = ids<A>(), .writes = ids<B>(), .fn = [&](int b, int e) {
           auto a = std::as_const(w).column<A>(t);
           auto bb = w.column<B>(t);
           for (int i = b; i < e; ++i)
             bb[i].v = bb[i].v ^ static_cast<int32_t>(static_cast<uint32_t>(a[i].v) * 7u);
         }});
  s.add({.name = "c", .reads = ids<A>(), .writes = ids<C>(), .fn = [&](int b, int e) {
           auto a = std::as_const(w).column<A>(t);
           auto c = w.column<C>(t);
           for (int i = b; i < e; ++i) c[i].v += a[i].v % 13;
         }});
  Executor exec(threads);
  for (int k = 0; k < 20; ++k) s.run(exec, envs);
  return w.state_hash();
}
}  // namespace

TEST_CASE("a schedule gives the same state for 1 and 2 threads, fused or staged") {
  for (int envs : {1, 7, 64, 1000}) {
    uint64_t h = run_chain(1, true, envs);
    CHECK(run_chain(2, true, envs) == h);
    CHECK(run_chain(1, false, envs) == h);
    CHECK(run_chain(2, false, envs) == h);
  }
}

TEST_CASE("a system that is not env-local switches the schedule to stages") {
  Schedule s;
  s.add({.name = "x", .reads = {}, .writes = ids<A>(), .fn = [](int, int) {}});
  CHECK(s.fused());
  s.add({.name = "y", .reads = ids<A>(), .writes = {}, .fn = [](int, int) {}, .env_local = false});
  CHECK_FALSE(s.fused());
}

TEST_CASE("the executor covers every index exactly once") {
  for (int threads : {1, 2, 3}) {
    Executor exec(threads);
    std::vector<std::atomic<int>> hits(10007);
    exec.parallel_for(10007, 16, [&](int b, int e) {
      for (int i = b; i < e; ++i) hits[static_cast<size_t>(i)]++;
    });
    for (auto& h : hits) CHECK(h.load() == 1);
  }
}

TEST_CASE("a substep loop runs its members in order per substep, `every` thins a member") {
  for (int threads : {1, 2})
    for (bool fusion : {true, false}) {
      const int envs = 37, count = 10;
      World w(envs);
      TableId t = w.create_table<A, B, C>("t", 1);
      Schedule s;
      s.set_fusion(fusion);
      std::vector<SystemDesc> body;
      // B counts the substeps on which A was already incremented: the order must hold.
      body.push_back({.name = "incA", .reads = {}, .writes = ids<A>(), .fn = [&](int b, int e) {
                        auto a = w.column<A>(t);
                        for (int i = b; i < e; ++i) ++a[static_cast<size_t>(i)].v;
                      }});
      body.push_back({.name = "everyThird",
                      .reads = ids<A>(),
                      .writes = ids<B>(),
                      .fn =
                          [&](int b, int e) {
                            auto a = std::as_const(w).column<A>(t);
                            auto bb = w.column<B>(t);
                            for (int i = b; i < e; ++i)
                              bb[static_cast<size_t>(i)].v =
                                  bb[static_cast<size_t>(i)].v * 100 + a[static_cast<size_t>(i)].v;
                          },
                      .every = 3});
      // And one at an offset: substeps 1, 5, 9 (k % 4 == 1) see A = 2, 6, 10.
      body.push_back({.name = "offset",
                      .reads = ids<A>(),
                      .writes = ids<C>(),
                      .fn =
                          [&](int b, int e) {
                            auto a = std::as_const(w).column<A>(t);
                            auto cc = w.column<C>(t);
                            for (int i = b; i < e; ++i)
                              cc[static_cast<size_t>(i)].v =
                                  cc[static_cast<size_t>(i)].v * 100 + a[static_cast<size_t>(i)].v;
                          },
                      .every = 4,
                      .offset = 1});
      s.add_substeps("loop", count, std::move(body));
      REQUIRE(s.systems().size() == 1);
      CHECK(s.systems()[0].writes == ids<A, B, C>());
      CHECK(s.systems()[0].reads.empty());  // A is written by the loop, so not listed as read
      Executor exec(threads);
      s.run(exec, envs);
      auto a = w.column<A>(t);
      auto bb = w.column<B>(t);
      for (int i = 0; i < envs; ++i) {
        CHECK(a[static_cast<size_t>(i)].v == count);
        // Substeps 0, 3, 6, 9 see A = 1, 4, 7, 10 after incA ran.
        CHECK(bb[static_cast<size_t>(i)].v == ((1 * 100 + 4) * 100 + 7) * 100 + 10);
        CHECK(w.column<C>(t)[static_cast<size_t>(i)].v == (2 * 100 + 6) * 100 + 10);
      }
    }
}

TEST_CASE("a balanced parallel_for covers every index once, in chunks of the grain") {
  for (int threads : {1, 2, 3}) {
    Executor exec(threads);
    std::vector<std::atomic<int>> hits(101);
    std::atomic<int> oversize{0};
    exec.parallel_for(
        101, 4,
        [&](int b, int e) {
          if (e - b > 4) ++oversize;
          for (int i = b; i < e; ++i) ++hits[static_cast<size_t>(i)];
        },
        /*balance=*/true);
    for (auto& h : hits) CHECK(h.load() == 1);
    if (threads > 1) CHECK(oversize.load() == 0);
  }
}

TEST_CASE("profiling counts time per system and per substep member") {
  World w(8);
  Schedule s;
  std::vector<SystemDesc> body;
  body.push_back({.name = "member", .reads = {}, .writes = ids<A>(), .fn = [](int, int) {
                    volatile int x = 0;
                    for (int k = 0; k < 1000; ++k) x = x + k;
                  }});
  s.add_substeps("loop", 5, std::move(body));
  s.add({.name = "after", .reads = ids<A>(), .writes = ids<B>(), .fn = [](int, int) {}});
  Executor exec(1);
  s.run(exec, 8);  // profiling off: nothing counted
  for (const auto& [name, sec] : s.profile()) CHECK(sec == 0.0);
  s.set_profiling(true);
  s.run(exec, 8);
  auto p = s.profile();
  REQUIRE(p.size() == 3);
  CHECK(p[0].first == "loop");
  CHECK(p[1].first == "member");
  CHECK(p[2].first == "after");
  CHECK(p[1].second > 0.0);
  CHECK(p[0].second >= p[1].second);  // the loop's time includes its members'
  CHECK(s.substep_members(0).size() == 1);
  CHECK(s.substep_members(1).empty());
  s.reset_profile();
  for (const auto& [name, sec] : s.profile()) CHECK(sec == 0.0);
}

TEST_CASE("run_envs runs every stage over the given envs only, on the calling thread") {
  World w(4);
  TableId t = w.create_table<A, B>("t", 1);
  Schedule s;
  s.add({.name = "a", .reads = {}, .writes = ids<A>(), .fn = [&](int b, int e) {
           for (int i = b; i < e; ++i) w.column<A>(t)[static_cast<size_t>(i)].v += 1;
         }});
  s.add({.name = "b", .reads = ids<A>(), .writes = ids<B>(), .fn = [&](int b, int e) {
           for (int i = b; i < e; ++i)
             w.column<B>(t)[static_cast<size_t>(i)].v =
                 10 * std::as_const(w).column<A>(t)[static_cast<size_t>(i)].v;
         }});
  s.run_envs(2, 3);
  s.run_envs(2, 3);
  for (int i = 0; i < 4; ++i) {
    CHECK(w.column<A>(t)[static_cast<size_t>(i)].v == (i == 2 ? 2 : 0));
    CHECK(w.column<B>(t)[static_cast<size_t>(i)].v == (i == 2 ? 20 : 0));  // b saw a's write
  }
}
