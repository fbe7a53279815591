// The declared-access check: while a system runs, the columns and output buffers it touches must
// be in its declared reads / writes (engine/access.hpp).
#include <doctest/doctest.h>

#include <string>
#include <utility>
#include <vector>

#include "engine/batch_env.hpp"
#include "engine/executor.hpp"
#include "engine/schedule.hpp"
#include "engine/world.hpp"
#include "tests/common/helpers.hpp"

namespace {
struct Declared {
  int32_t v = 0;
};
struct Undeclared {
  int32_t v = 0;
};
struct ReadOnly {
  int32_t v = 0;
};

using namespace ige;

// Runs the schedule once (1 thread: a failing check throws on the calling thread) and returns
// the message of the assert that fired, or "" when none did.
std::string run_message(Schedule& s, int envs) {
  Executor exec(1);
  try {
    s.run(exec, envs);
  } catch (const test::AssertFired& e) {
    return e.what();
  }
  return "";
}
bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}
}  // namespace

TEST_CASE("a system writing a column it did not declare fails, naming the system and component") {
  for (bool fusion : {true, false}) {
    World w(4);
    TableId t = w.create_table<Declared, Undeclared>("t", 1);
    Schedule s;
    s.set_fusion(fusion);
    s.add({.name = "sneaky", .reads = {}, .writes = ids<Declared>(), .fn = [&](int b, int e) {
             auto u = w.column<Undeclared>(t);
             for (int i = b; i < e; ++i) ++u[static_cast<size_t>(i)].v;
           }});
    // A second, unrelated system keeps the staged path's multi-system stage in play.
    s.add({.name = "other", .reads = {}, .writes = {}, .fn = [](int, int) {}});
    std::string msg = run_message(s, 4);
    CAPTURE(fusion);
    CAPTURE(msg);
    CHECK(contains(msg, "'sneaky'"));
    CHECK(contains(msg, "Undeclared"));
    CHECK(contains(msg, "writes"));
    // A const read of it is undeclared too.
    Schedule r;
    r.set_fusion(fusion);
    r.add({.name = "peek", .reads = {}, .writes = {}, .fn = [&](int, int) {
             (void)std::as_const(w).column<Undeclared>(t);
           }});
    msg = run_message(r, 4);
    CAPTURE(msg);
    CHECK(contains(msg, "'peek'"));
    CHECK(contains(msg, "Undeclared"));
  }
}

TEST_CASE("a declared write passes, and a const read of a declared write passes") {
  for (bool fusion : {true, false}) {
    World w(8);
    TableId t = w.create_table<Declared>("t", 1);
    Schedule s;
    s.set_fusion(fusion);
    s.add({.name = "inc", .reads = {}, .writes = ids<Declared>(), .fn = [&](int b, int e) {
             auto d = w.column<Declared>(t);
             (void)std::as_const(w).column<Declared>(t);
             for (int i = b; i < e; ++i) ++d[static_cast<size_t>(i)].v;
           }});
    CHECK(run_message(s, 8).empty());
    CHECK(w.column<Declared>(t)[7].v == 1);
  }
}

TEST_CASE("a column declared only in reads: a const read passes, a mutable access fails") {
  World w(4);
  TableId t = w.create_table<Declared, ReadOnly>("t", 1);
  Schedule ok;
  ok.add({.name = "reader",
          .reads = ids<ReadOnly>(),
          .writes = ids<Declared>(),
          .fn = [&](int b, int e) {
            auto r = std::as_const(w).column<ReadOnly>(t);
            auto d = w.column<Declared>(t);
            for (int i = b; i < e; ++i) d[static_cast<size_t>(i)].v = r[static_cast<size_t>(i)].v;
          }});
  CHECK(run_message(ok, 4).empty());

  Schedule bad;
  bad.add(
      {.name = "reader_that_writes", .reads = ids<ReadOnly>(), .writes = {}, .fn = [&](int, int) {
         (void)w.column<ReadOnly>(t);
       }});
  std::string msg = run_message(bad, 4);
  CAPTURE(msg);
  CHECK(contains(msg, "'reader_that_writes'"));
  CHECK(contains(msg, "ReadOnly"));
  CHECK(contains(msg, "only in its reads"));
}

TEST_CASE("a substep-loop member is checked against its own declaration, not the loop's union") {
  World w(3);
  TableId t = w.create_table<Declared, Undeclared>("t", 1);
  auto build = [&](Schedule& s, bool second_touches_first) {
    std::vector<SystemDesc> body;
    body.push_back({.name = "first", .reads = {}, .writes = ids<Declared>(), .fn = [&](int, int) {
                      (void)w.column<Declared>(t);
                    }});
    body.push_back({.name = "second",
                    .reads = {},
                    .writes = ids<Undeclared>(),
                    .fn = [&, second_touches_first](int, int) {
                      (void)w.column<Undeclared>(t);
                      // Declared by the loop (through "first"), not by "second".
                      if (second_touches_first) (void)std::as_const(w).column<Declared>(t);
                    }});
    s.add_substeps("loop", 2, std::move(body));
  };
  for (bool fusion : {true, false}) {
    Schedule ok;
    ok.set_fusion(fusion);
    build(ok, false);
    CHECK(run_message(ok, 3).empty());
    Schedule bad;
    bad.set_fusion(fusion);
    build(bad, true);
    REQUIRE(bad.systems()[0].writes == ids<Declared, Undeclared>());  // the loop declares both
    std::string msg = run_message(bad, 3);
    CAPTURE(fusion);
    CAPTURE(msg);
    CHECK(contains(msg, "'second'"));
    CHECK(contains(msg, "Declared"));
  }
}

TEST_CASE("no check outside systems, also after a system failed the check") {
  World w(2);
  TableId t = w.create_table<Undeclared>("t", 1);
  CHECK(running_system() == nullptr);
  w.column<Undeclared>(t)[0].v = 5;  // a test, an app or reset: anything goes
  CHECK(std::as_const(w).column<Undeclared>(t)[0].v == 5);
  Schedule s;
  s.add({.name = "sneaky", .reads = {}, .writes = {}, .fn = [&](int, int) {
           (void)w.column<Undeclared>(t);
         }});
  CHECK_FALSE(run_message(s, 2).empty());
  CHECK(running_system() == nullptr);  // the failed system's scope was left
  w.column<Undeclared>(t)[1].v = 6;
  CHECK(w.column<Undeclared>(t)[1].v == 6);
}

TEST_CASE("an exclusive system touches anything and conflicts with every system") {
  World w(4);
  TableId t = w.create_table<Declared, Undeclared, ReadOnly>("t", 1);
  Schedule s;
  s.add({.name = "reads_nothing", .reads = {}, .writes = {}, .fn = [](int, int) {}});
  s.add({.name = "everything",
         .reads = {},
         .writes = {},
         .fn =
             [&](int b, int e) {
               for (int i = b; i < e; ++i) {
                 ++w.column<Declared>(t)[static_cast<size_t>(i)].v;
                 ++w.column<Undeclared>(t)[static_cast<size_t>(i)].v;
                 ++w.column<ReadOnly>(t)[static_cast<size_t>(i)].v;
               }
             },
         .exclusive = true});
  s.add({.name = "also_nothing", .reads = {}, .writes = {}, .fn = [](int, int) {}});
  CHECK(conflicts(s.systems()[1], s.systems()[0]));
  CHECK(conflicts(s.systems()[2], s.systems()[1]));
  CHECK_FALSE(conflicts(s.systems()[0], s.systems()[2]));
  const auto& st = s.stages();
  REQUIRE(st.size() == 3);  // without `exclusive` all three would share one stage
  CHECK(st[1] == std::vector<int>{1});
  CHECK(s.fused());  // still env-local: one fused pass keeps the order
  CHECK(run_message(s, 4).empty());
  CHECK(w.column<Undeclared>(t)[3].v == 1);
}

namespace {
// A scene whose one system declares what `declare` says and touches every buffer accessor.
class BufferEnv final : public BatchEnv {
 public:
  enum Touch { kObs, kReward, kTerminated, kTruncated, kActions, kRngs, kNone };
  BufferEnv(Executor& exec, std::vector<ComponentId> reads, std::vector<ComponentId> writes,
            Touch touch)
      : BatchEnv(2, exec, /*max_episode_steps=*/1) {  // every step truncates and resets
    schedule().add({.name = "touch",
                    .reads = std::move(reads),
                    .writes = std::move(writes),
                    .fn = [this, touch](int b, int) {
                      switch (touch) {
                        case kObs:
                          obs_row(b)[0] = 1;
                          break;
                        case kReward:
                          reward_buffer()[b] = 1;
                          break;
                        case kTerminated:
                          terminated_buffer()[b] = 0;
                          break;
                        case kTruncated:
                          truncated_buffer()[b] = 0;
                          break;
                        case kActions:
                          (void)actions()[b];
                          break;
                        case kRngs:
                          rngs()[b].next_u32();
                          break;
                        case kNone:
                          break;
                      }
                    }});
    finalize(Space::box({1}, 0, 1), Space::discrete(2, {"a", "b"}), TaskInfo{});
  }
  bool is_success(int, double) const override { return false; }

 private:
  void reset_env(int env, Pcg32&) override { obs_row(env)[0] = 0; }
};

std::string step_message(BufferEnv& env) {
  env.reset(1);
  std::vector<int32_t> a(2, 0);
  try {
    env.step(a);
  } catch (const test::AssertFired& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("BatchEnv's buffer accessors check their tags; the engine's own systems pass") {
  Executor exec(1);
  struct Case {
    BufferEnv::Touch touch;
    std::vector<ComponentId> reads, writes;  // the truthful declaration
    const char* tag;
  };
  std::vector<Case> cases = {
      {BufferEnv::kObs, {}, ids<ObservationBuffer>(), "ObservationBuffer"},
      {BufferEnv::kReward, {}, ids<RewardBuffer>(), "RewardBuffer"},
      {BufferEnv::kTerminated, {}, ids<DoneBuffer>(), "DoneBuffer"},
      {BufferEnv::kTruncated, {}, ids<TruncatedBuffer>(), "TruncatedBuffer"},
      {BufferEnv::kActions, ids<Action>(), {}, "Action"},
      {BufferEnv::kRngs, {}, ids<Pcg32>(), "Pcg32"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.tag);
    BufferEnv truthful(exec, c.reads, c.writes, c.touch);
    CHECK(step_message(truthful).empty());
    BufferEnv silent(exec, {}, {}, c.touch);
    std::string msg = step_message(silent);
    CAPTURE(msg);
    CHECK(contains(msg, "'touch'"));
    CHECK(contains(msg, c.tag));
  }
  // Reading a buffer one only writes is allowed; writing one declared as read is not.
  BufferEnv read_as_write(exec, ids<Action, RewardBuffer>(), {}, BufferEnv::kReward);
  CHECK(contains(step_message(read_as_write), "only in its reads"));
  // time_limit (truncated flags) and the exclusive auto_reset (reset_env) pass with the check on.
  BufferEnv none(exec, {}, {}, BufferEnv::kNone);
  CHECK(step_message(none).empty());
  CHECK(none.truncated()[1] == 1);
}
