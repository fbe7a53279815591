// The rating service (cache, shared files, resume, de-duplicated misses, replay) and prefill.
#include <doctest/doctest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/batch_env.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/dictionary.hpp"
#include "systems/llm/prefill.hpp"
#include "systems/llm/prompt.hpp"
#include "systems/llm/rater.hpp"
#include "systems/llm/rating_service.hpp"
#include "systems/llm/reply.hpp"
#include "tests/systems/llm/llm_fixtures.hpp"

using namespace ige;
using namespace ige::llm;
using namespace ige::llm::test;

namespace {
// The rules rater behind another backend name (so the service treats it as remote), counting
// the prompts it is asked.
class CountingRemote final : public Rater {
 public:
  CountingRemote(std::unique_ptr<Rater> inner, int* asked) : inner_(std::move(inner)), n_(asked) {}
  std::string backend() const override { return "remote-test"; }
  std::string model() const override { return "m"; }
  void rate(std::span<const RateRequest> requests, const std::vector<std::string>& actions,
            std::span<RateReply> out, const ReplyCallback& on_reply) override {
    *n_ += static_cast<int>(requests.size());
    inner_->rate(requests, actions, out, on_reply);
  }

 private:
  std::unique_ptr<Rater> inner_;
  int* n_;
};
}  // namespace

TEST_CASE("rating service: a remote rater is not asked for what a run sharing the file stored") {
  std::string path = tmp_file("shared-svc.sqlite");
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "8"}}, 4, exec);
  env->reset(3);
  std::vector<uint64_t> keys(4);
  std::vector<float> ra(8), rb(8);
  std::vector<uint8_t> found(4);
  int asked_a = 0, asked_b = 0;
  auto remote = [&](int* n) {
    return std::make_unique<CountingRemote>(make_rules_rater(scene_rules("deepsea", {}), 0, 1), n);
  };
  // Both open the file while it is empty; A rates the start state first.
  RatingService a(env->task(), PromptStyle::kDirect, remote(&asked_a), path);
  RatingService b(env->task(), PromptStyle::kDirect, remote(&asked_b), path);
  keys_of(*env, keys);
  a.lookup(*env, keys, exec, ra, found);
  CHECK(asked_a == 1);
  b.lookup(*env, keys, exec, rb, found);
  CHECK(asked_b == 0);  // read back from the file, not asked
  CHECK(b.counters().shared_hits == 1);
  CHECK(b.counters().queries == 0);
  CHECK(rb == ra);
  for (int i = 0; i < 4; ++i) CHECK(found[static_cast<size_t>(i)] == 1);
}

TEST_CASE("rating service: a resumed run's cache and counters, and ratings stored after it") {
  std::string path = tmp_file("resume-svc.sqlite");
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "8"}}, 2, exec);
  std::vector<uint64_t> keys(2);
  std::vector<float> r(4);
  std::vector<uint8_t> found(2);
  const std::vector<int32_t> right = {1, 1};
  int asked = 0;
  auto remote = [&] {
    return std::make_unique<CountingRemote>(make_rules_rater(scene_rules("deepsea", {}), 0, 1),
                                            &asked);
  };
  ByteWriter saved;
  RatingCounters at_save, unbroken;
  {
    RatingService svc(env->task(), PromptStyle::kDirect, remote(), path);
    env->reset(3);
    keys_of(*env, keys);
    svc.lookup(*env, keys, exec, r, found);  // the start state
    svc.save_state(saved);
    at_save = svc.counters();
    env->step(right);
    keys_of(*env, keys);
    svc.lookup(*env, keys, exec, r, found);  // (1, 1): rated after the save, then "killed"
    unbroken = svc.counters();
    CHECK(svc.size() == 2);
  }
  CHECK(asked == 2);
  RatingService resumed(env->task(), PromptStyle::kDirect, remote(), path);
  CHECK(resumed.size() == 2);  // the file has both
  ByteReader in(saved.data(), "test");
  resumed.load_state(in);
  CHECK(resumed.size() == 1);  // as at the save
  CHECK(resumed.counters().queries == at_save.queries);
  env->reset(3);
  env->step(right);
  keys_of(*env, keys);
  resumed.lookup(*env, keys, exec, r, found);
  CHECK(asked == 2);  // served from the file, not asked again
  CHECK(resumed.counters().queries == unbroken.queries);
  CHECK(resumed.counters().hits == unbroken.hits);
  CHECK(resumed.size() == 2);
  CHECK(found[0] == 1);
  CHECK(r[1] == 1.0f);  // (1, 1) is on the diagonal: right is rated 1
  // A cache the file cannot give back is refused.
  ByteWriter foreign;
  foreign.put_vec(std::vector<uint64_t>{42});
  foreign.put(RatingCounters{});
  ByteReader bad(foreign.data(), "test");
  CHECK_THROWS_AS(resumed.load_state(bad), UsageError);
}

TEST_CASE("rating service: de-duplicated misses, one query per state, replay counts misses") {
  std::string path = tmp_file("svc.sqlite");
  Executor exec(2);
  auto env = make_env("deepsea", {{"size", "8"}}, 64, exec);
  env->reset(3);
  std::vector<uint64_t> keys(64);
  std::vector<float> r(128);
  std::vector<uint8_t> found(64);
  {
    RatingService svc(env->task(), PromptStyle::kDirect,
                      make_rules_rater(scene_rules("deepsea", {}), 0, 1), path);
    keys_of(*env, keys);
    svc.lookup(*env, keys, exec, r, found);
    CHECK(svc.counters().queries == 1);  // 64 envs, one start state
    CHECK(svc.counters().hits == 0);
    for (int i = 0; i < 64; ++i) CHECK(found[static_cast<size_t>(i)] == 1);
    CHECK(r[1] == 1.0f);
    std::vector<int32_t> act(64);
    for (int i = 0; i < 64; ++i) act[static_cast<size_t>(i)] = i % 2;
    env->step(act);
    keys_of(*env, keys);
    svc.lookup(*env, keys, exec, r, found);
    CHECK(svc.counters().queries == 3);  // two new states
    CHECK(svc.size() == 3);
  }
  // A second service on the same file answers everything from D.
  env->reset(3);
  RatingService again(env->task(), PromptStyle::kDirect,
                      make_rules_rater(scene_rules("deepsea", {}), 0, 1), path);
  CHECK(again.size() == 3);
  keys_of(*env, keys);
  again.lookup(*env, keys, exec, r, found);
  CHECK(again.counters().queries == 0);
  CHECK(again.counters().hits == 64);
  // Replay: no rater; an unseen state is a miss, never invented.
  RatingService replay(env->task(), PromptStyle::kDirect, nullptr, path);
  std::vector<int32_t> down(64, 0);
  for (int s = 0; s < 3; ++s) env->step(down);
  keys_of(*env, keys);
  replay.lookup(*env, keys, exec, r, found);
  CHECK(replay.counters().misses == 64);
  CHECK(found[0] == 0);
  // A different size is another context: nothing shared.
  auto env16 = make_env("deepsea", {{"size", "16"}}, 1, exec);
  RatingService other(env16->task(), PromptStyle::kDirect,
                      make_rules_rater(scene_rules("deepsea", {}), 0, 1), path);
  CHECK(other.size() == 0);
}

TEST_CASE("prefill rates every reachable DeepSea state") {
  std::string path = tmp_file("prefill.sqlite");
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "10"}}, 1, exec);
  RatingService svc(env->task(), PromptStyle::kDirect,
                    make_rules_rater(scene_rules("deepsea", {}), 0, 1), path);
  auto r = prefill(
      [&](int n) {
        return make_env("deepsea", {{"size", "10"}}, n, exec);
      },
      svc, 1, 100000);
  // Rows 0..8 are decision states (the bottom row ends the episode): x <= y there.
  CHECK(r.states_found == 9 * 10 / 2);
  CHECK(r.states_rated == 45);
  CHECK(svc.counters().queries == 45);
}

namespace {
// A scene with state keys but no phi(s) texts (no StateTexts): one cell, two actions.
class Mute final : public BatchEnv, public StateKeys {
 public:
  explicit Mute(Executor& exec) : BatchEnv(2, exec, /*max_episode_steps=*/1) {
    TaskInfo t;
    t.scene = "mute";
    t.action_names = {"a", "b"};
    finalize(Space::box({1}, 0, 1), Space::discrete(2, {"a", "b"}), std::move(t));
    offer<StateKeys>(this);
  }
  bool is_success(int, double) const override { return false; }
  void state_keys(std::span<uint64_t> out) const override {
    std::fill(out.begin(), out.end(), uint64_t{0});
  }

 private:
  void reset_env(int env, Pcg32&) override { obs_row(env)[0] = 0; }
};
}  // namespace

TEST_CASE("rating service: an env without state texts is refused, naming it and StateTexts") {
  Executor exec(1);
  Mute env(exec);
  env.reset(1);
  RatingService svc(env.task(), PromptStyle::kDirect, make_rules_rater(TaskRules{}, 0, 1), "");
  std::vector<uint64_t> keys(2);
  keys_of(env, keys);
  std::vector<float> r(4);
  std::vector<uint8_t> found(2);
  CHECK_THROWS_WITH_AS(svc.lookup(env, keys, exec, r, found),
                       "--scene mute has no state texts (StateTexts), which the LLM rating "
                       "service needs",
                       UsageError);
}
