// Auto-reset and the time limit, on a tiny scene made for the test: a counter that terminates
// when it reaches a per-env target drawn from the env's RNG.
#include <doctest/doctest.h>

#include "engine/batch_env.hpp"

namespace {
using namespace ige;

struct Counter {
  int32_t value = 0;
  int32_t target = 0;
};

class CounterEnv final : public BatchEnv {
 public:
  CounterEnv(int envs, Executor& exec, int limit) : BatchEnv(envs, exec, limit) {
    t_ = world().create_table<Counter>("counters", 1);
    schedule().add({.name = "count",
                    .reads = ids<Action>(),
                    .writes = ids<Counter, RewardBuffer, DoneBuffer, ObservationBuffer>(),
                    .fn = [this](int b, int e) {
                      auto c = world().column<Counter>(t_);
                      for (int i = b; i < e; ++i) {
                        c[i].value += actions()[i].value;
                        reward_buffer()[i] = static_cast<float>(actions()[i].value);
                        terminated_buffer()[i] = c[i].value >= c[i].target;
                        obs_buffer()[i] = static_cast<float>(c[i].value);
                      }
                    }});
    finalize(Space::box({1}, 0, 100), Space::discrete(2, {"stay", "count"}), TaskInfo{});
  }
  bool is_success(int, double r) const override { return r > 0; }
  int target(int env) { return world().column<Counter>(t_)[env].target; }

 private:
  void reset_env(int env, Pcg32& rng) override {
    auto& c = world().column<Counter>(t_)[env];
    c.value = 0;
    c.target = 2 + static_cast<int>(rng.below(5));
    obs_row(env)[0] = 0;
  }
  TableId t_;
};
}  // namespace

TEST_CASE("finished envs reset in the same step and keep their last observation") {
  Executor exec(1);
  CounterEnv env(3, exec, 0);
  env.reset(42);
  int target0 = env.target(0);
  std::vector<int32_t> ones(3, 1);
  for (int s = 1; s <= target0; ++s) {
    env.step(ones);
    if (s < target0) CHECK(env.terminated()[0] == 0);
  }
  CHECK(env.terminated()[0] == 1);
  CHECK(env.truncated()[0] == 0);
  CHECK(env.final_observations()[0] == static_cast<float>(target0));
  CHECK(env.observations()[0] == 0.0f);  // already reset
  env.step(ones);
  CHECK(env.terminated()[0] == 0);
  CHECK(env.observations()[0] == 1.0f);
}

TEST_CASE("the time limit truncates, and terminated wins over truncated") {
  Executor exec(1);
  CounterEnv env(4, exec, 3);
  env.reset(1);
  std::vector<int32_t> zeros(4, 0);
  env.step(zeros);
  env.step(zeros);
  CHECK(env.truncated()[0] == 0);
  env.step(zeros);
  for (int i = 0; i < 4; ++i) {
    CHECK(env.truncated()[i] == 1);
    CHECK(env.terminated()[i] == 0);
  }
  CHECK(env.task().max_episode_steps == 3);
}

TEST_CASE("an episode that terminates in the step its time limit ends is terminated only") {
  // Targets are 2 to 6; with a limit of 3 steps, envs with a target of 2 or 3 count so that they
  // reach it exactly in step 3 (both flags would fire there), the others stay and are truncated.
  constexpr int kEnvs = 64, kLimit = 3;
  Executor exec(1);
  CounterEnv env(kEnvs, exec, kLimit);
  env.reset(5);
  std::vector<int> target(kEnvs);
  for (int i = 0; i < kEnvs; ++i) target[static_cast<size_t>(i)] = env.target(i);
  std::vector<int32_t> a(kEnvs);
  for (int step = 1; step <= kLimit; ++step) {
    for (int i = 0; i < kEnvs; ++i) {
      const int t = target[static_cast<size_t>(i)];
      a[static_cast<size_t>(i)] = t <= kLimit && step > kLimit - t ? 1 : 0;
    }
    env.step(a);
    if (step < kLimit)
      for (int i = 0; i < kEnvs; ++i) {
        CHECK(env.terminated()[i] == 0);
        CHECK(env.truncated()[i] == 0);
      }
  }
  int both = 0, limit_only = 0;
  for (int i = 0; i < kEnvs; ++i) {
    const bool reaches = target[static_cast<size_t>(i)] <= kLimit;
    CHECK(env.terminated()[i] == (reaches ? 1 : 0));
    CHECK(env.truncated()[i] == (reaches ? 0 : 1));
    (reaches ? both : limit_only) += 1;
  }
  CHECK(both > 0);
  CHECK(limit_only > 0);
}

TEST_CASE("the same seed gives the same hash on 1 and 2 threads") {
  auto run = [](int threads) {
    Executor exec(threads);
    CounterEnv env(1000, exec, 5);
    env.reset(9);
    std::vector<int32_t> a(1000);
    for (int s = 0; s < 50; ++s) {
      for (int i = 0; i < 1000; ++i) a[i] = (i * 31 + s * 7) % 3 == 0;
      env.step(a);
    }
    return env.state_hash();
  };
  CHECK(run(1) == run(2));
}

TEST_CASE("actions outside the space are named") {
  Executor exec(1);
  CounterEnv env(2, exec, 0);
  std::vector<int32_t> bad{0, 2};
  CHECK(env.check_actions(bad).find("env 1") != std::string::npos);
  std::vector<int32_t> good{0, 1};
  CHECK(env.check_actions(good).empty());
}

TEST_CASE(
    "reset_each: env i starts as a one-env instance reset with seeds[i]; reset_next as "
    "the automatic reset") {
  Executor exec(1);
  CounterEnv batch(4, exec, 0);
  const std::vector<uint64_t> seeds = {10, 11, 12, 13};
  batch.reset_each(seeds);
  std::vector<int> one_targets;
  for (uint64_t s : seeds) {
    CounterEnv one(1, exec, 0);
    one.reset(s);
    one_targets.push_back(one.target(0));
  }
  std::vector<int> targets;
  for (int i = 0; i < 4; ++i) targets.push_back(batch.target(i));
  CHECK(targets == one_targets);
  CHECK_THROWS_AS(batch.reset_each(std::vector<uint64_t>{1, 2}), UsageError);

  // reset_next(i) draws what the automatic reset would have drawn: two envs from one seed, one
  // runs into its episode end (auto-reset), the other is restarted by hand at the same point.
  // A seed whose second episode's target differs from its first, so a restart from the seed
  // itself would be told apart.
  CounterEnv a(1, exec, 0), b(1, exec, 0);
  std::vector<int32_t> one = {1};
  uint64_t seed = 0;
  int t = 0;
  for (;; ++seed) {
    a.reset(seed);
    t = a.target(0);
    for (int s = 0; s < t; ++s) a.step(one);  // ends: the next episode starts from the stream
    if (a.target(0) != t) break;
  }
  b.reset(seed);
  for (int s = 0; s < t - 1; ++s) b.step(one);
  b.reset_next(0);
  CHECK(a.target(0) == b.target(0));
  CHECK(a.observations()[0] == b.observations()[0]);
  CHECK(b.terminated()[0] == 0);
  CHECK_THROWS_AS(b.reset_next(1), UsageError);
}
