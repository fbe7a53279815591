// The capability seam (engine/capabilities.hpp): what an env offers beside its core, what a
// consumer that asks for a missing one is told, and what a DistributedVecEnv forwards.
#include <doctest/doctest.h>

#include <algorithm>
#include <memory>

#include "engine/batch_env.hpp"
#include "engine/comm.hpp"
#include "engine/distributed_env.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"

using namespace ige;

namespace {
// The least a scene can be: a core and nothing else of its own. Every step ends the episode.
class BareEnv final : public BatchEnv {
 public:
  BareEnv(int envs, Executor& exec) : BatchEnv(envs, exec, /*max_episode_steps=*/1) {
    TaskInfo t;
    t.scene = "bare";
    t.action_names = {"a", "b"};
    finalize(Space::box({1}, 0, 1), Space::discrete(2, {"a", "b"}), std::move(t));
  }
  bool is_success(int, double) const override { return false; }

 private:
  void reset_env(int env, Pcg32&) override { obs_row(env)[0] = 0; }
};

// BareEnv plus state keys, offered in its constructor.
class KeyedEnv final : public BatchEnv, public StateKeys {
 public:
  KeyedEnv(int envs, Executor& exec) : BatchEnv(envs, exec, 1) {
    TaskInfo t;
    t.scene = "keyed";
    t.action_names = {"a", "b"};
    finalize(Space::box({1}, 0, 1), Space::discrete(2, {"a", "b"}), std::move(t));
    offer<StateKeys>(this);
  }
  bool is_success(int, double) const override { return false; }
  void state_keys(std::span<uint64_t> out) const override {
    for (size_t i = 0; i < out.size(); ++i) out[i] = 100 + i;
  }

 private:
  void reset_env(int env, Pcg32&) override { obs_row(env)[0] = 0; }
};
}  // namespace

TEST_CASE("capabilities: a scene has only what it offers; BatchEnv offers snapshots and splits") {
  Executor exec(1);
  BareEnv bare(2, exec);
  const VecEnv& env = bare;
  CHECK(env.capability<StateKeys>() == nullptr);
  CHECK(env.capability<StateTexts>() == nullptr);
  CHECK(env.capability<NamedActions>() == nullptr);
  CHECK(env.capability<OneHotObservations>() == nullptr);
  CHECK(env.capability<SceneGeometry>() == nullptr);
  CHECK(env.capability<Snapshots>() == static_cast<const Snapshots*>(&bare));
  CHECK(env.capability<SplitBatch>() == static_cast<const SplitBatch*>(&bare));

  KeyedEnv keyed(3, exec);
  const StateKeys* k = static_cast<const VecEnv&>(keyed).capability<StateKeys>();
  REQUIRE(k == static_cast<const StateKeys*>(&keyed));  // the interface, not the env's address
  std::vector<uint64_t> keys(3);
  k->state_keys(keys);
  CHECK(keys == std::vector<uint64_t>{100, 101, 102});
}

TEST_CASE("capabilities: asking for one a scene lacks names the scene, it and what needs it") {
  Executor exec(1);
  BareEnv env(2, exec);
  CHECK_THROWS_WITH_AS(
      require<StateTexts>(static_cast<const VecEnv&>(env), "the LLM rating service"),
      "--scene bare has no state texts (StateTexts), which the LLM rating "
      "service needs",
      UsageError);
  CHECK_THROWS_WITH_AS(require<SceneGeometry>(static_cast<VecEnv&>(env), "ige render"),
                       doctest::Contains("no scene geometry (SceneGeometry), which ige render"),
                       UsageError);
  CHECK(&require<Snapshots>(static_cast<VecEnv&>(env), "a resume file") ==
        static_cast<Snapshots*>(&env));
}

TEST_CASE("capabilities: a DistributedVecEnv forwards what its local env offers, nothing more") {
  Executor exec(1);
  DistributedVecEnv bare(std::make_unique<BareEnv>(4, exec), 4, Comm::self());
  CHECK(bare.capability<StateKeys>() == nullptr);
  CHECK(bare.capability<StateTexts>() == nullptr);
  CHECK(bare.capability<NamedActions>() == nullptr);
  CHECK(bare.capability<OneHotObservations>() == nullptr);
  CHECK(bare.capability<SceneGeometry>() == nullptr);  // render never runs on a split batch
  CHECK(bare.capability<SplitBatch>() == nullptr);     // no split of a split
  CHECK(bare.capability<Snapshots>() != nullptr);      // each rank saves its own part

  DistributedVecEnv keyed(std::make_unique<KeyedEnv>(3, exec), 3, Comm::self());
  REQUIRE(keyed.capability<StateKeys>() != nullptr);
  CHECK(keyed.capability<StateTexts>() == nullptr);
  keyed.reset(1);
  std::vector<uint64_t> keys(3);
  keyed.capability<StateKeys>()->state_keys(keys);
  CHECK(keys == std::vector<uint64_t>{100, 101, 102});
}
