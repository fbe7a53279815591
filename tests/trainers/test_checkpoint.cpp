// Trainers: checkpoints (policy.json) and the checkpoint policy.
#include <doctest/doctest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "tests/trainers/support.hpp"
#include "trainers/checkpoint.hpp"

using namespace ige;
using namespace ige::train;
using namespace ige::train::test;
namespace fs = std::filesystem;

TEST_CASE("checkpoints round-trip and CheckpointPolicy checks the env") {
  Executor exec(1);
  TrainConfig c = small_config(16, 16 * 8 * 4);
  auto env = make_env("deepsea", {{"size", "6"}}, 16, exec);
  PpoTrainer t(*env, nullptr, c, exec, {});
  t.train({});
  std::string dir = tmp_dir("ckpt");
  save_checkpoint(dir, t.model(),
                  {"deepsea", "paper", {"down", "down-right"}, t.env_steps(), "rl"});
  CHECK(fs::exists(fs::path(dir) / "checkpoint" / "policy.json"));
  CHECK_FALSE(fs::exists(fs::path(dir) / "checkpoint" / "policy.json.tmp"));
  CheckpointPolicy p = CheckpointPolicy::load(dir);
  p.check_env(*env);
  std::vector<int32_t> a(16), b(16);
  p.act(env->observations(), 16, a);
  // The same as the trainer's own greedy forward.
  std::vector<float> norm(16 * 4), logits(32), vals(16);
  t.model().normalize(env->observations(), 16, norm);
  ForwardWork w;
  forward_batch(t.model(), norm, 16, 8, exec, w, logits, vals);
  greedy_actions(logits, 16, 2, b);
  CHECK(a == b);
  // Sampling: row i draws one uniform from its own stream through the softmax of its logits.
  std::vector<Pcg32> rngs, copy;
  for (uint64_t i = 0; i < 16; ++i) rngs.push_back(Pcg32::from(5, i));
  copy = rngs;
  p.sample(env->observations(), 16, rngs, a);
  for (size_t i = 0; i < 16; ++i) {
    float logp = 0;
    CHECK(a[i] == sample_softmax(logits.data() + 2 * i, 2, copy[i].uniform(), &logp));
    CHECK(rngs[i].state == copy[i].state);
  }
  auto bsuite = make_env("deepsea", {{"variant", "bsuite"}, {"size", "6"}}, 1, exec);
  CHECK_THROWS_AS(p.check_env(*bsuite), UsageError);
  CHECK_THROWS_AS(p.check_env(*bsuite, true), UsageError);  // 36 observation values, not 4
  // Another variant with the same spaces (as a ROMAN case is): refused unless asked for.
  std::string other = tmp_dir("ckpt-other");
  save_checkpoint(other, t.model(), {"deepsea", "other", {"down", "down-right"}, 0, "rl"});
  CheckpointPolicy q = CheckpointPolicy::load(other);
  CHECK_THROWS_AS(q.check_env(*env), UsageError);
  q.check_env(*env, true);
  CHECK_THROWS_AS(CheckpointPolicy::load(tmp_dir("empty")), UsageError);
  // A format field of another type is "not a checkpoint", not a JSON type error.
  CHECK_THROWS_AS(parse_checkpoint(R"({"format": 1})", "x"), UsageError);
  CHECK_THROWS_AS(parse_checkpoint(R"([1])", "x"), UsageError);
  // A critic with two value heads round-trips with both.
  TrainConfig c2 = c;
  c2.intrinsic.method = "count";
  c2.ppo.intrinsic_head = true;
  PpoTrainer t2(*env, nullptr, c2, exec, make_modules(c2, 4, 2, nullptr));
  t2.train({});
  std::string two = tmp_dir("ckpt-two");
  save_checkpoint(two, t2.model(), {"deepsea", "paper", {"down", "down-right"}, 0, "count"});
  ActorCritic back = load_checkpoint(two, nullptr);
  CHECK(back.value_heads == 2);
  CHECK(back.critic.sizes().back() == 2);
  auto pc = t2.model().critic.params();
  auto bc = back.critic.params();
  CHECK(std::vector<float>(pc.begin(), pc.end()) == std::vector<float>(bc.begin(), bc.end()));
}
