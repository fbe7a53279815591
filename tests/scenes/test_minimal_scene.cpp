// The minimal scene of docs/adding-a-scene.md, built step by step as the page describes (the
// page's code blocks are copied from this file, between the "Step" markers): a one-dimensional
// corridor on the engine's BatchEnv, World and schedule. Then the checks a new scene's tests make:
// spaces and buffer shapes, the schedule's stages, auto-reset and the time limit, the same state
// hash on 1 and 2 threads and for a split batch, snapshots, the offline rules, and its SceneInfo.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "engine/batch_env.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "engine/snapshot.hpp"
#include "scenes/registry.hpp"
#include "scenes/scene_args.hpp"
#include "scenes/scene_flags.hpp"
#include "scenes/scene_info.hpp"

namespace ige::corridor {

// --- Step 1: components ---
/// The agent's cell: 0 .. length - 1 (the goal). One row per env.
struct Position {
  int32_t cell = 0;
};
static_assert(sizeof(Position) == 4);

/// A corridor cell, shared by every env (stored once): 1 for the goal.
struct Cell {
  uint8_t goal = 0;
};
static_assert(sizeof(Cell) == 1);
// --- end ---

// --- Step 2: the configuration and its flags ---
struct Config {
  int length = 5;             ///< cells, 2 .. 1000
  double slip = 0;            ///< chance that a move fails (drawn from the env's stream), 0 .. 1
  int max_episode_steps = 0;  ///< time limit in steps (0: none)
};

/// Every flag once: its name, help, the member it sets (whose initialiser is the default help
/// shows) and its range.
const SceneFlagTable<Config>& flag_table() {
  static const SceneFlagTable<Config> t =
      SceneFlagTable<Config>()
          .integer("length", "cells, 2 to 1000", &Config::length, 2, 1000)
          .real("slip", "chance that a move fails, 0 to 1", &Config::slip, 0.0, 1.0)
          .integer("max-steps", "time limit in steps that sets truncated",
                   &Config::max_episode_steps, 0, 1 << 30, "none");
  return t;
}

/// The config the flags give; a bad value throws UsageError naming the flag.
Config parse_config(const SceneArgs& args) {
  return flag_table().parse(args);
}
// --- end ---

// --- Step 3: the offline rater's rules ---
/// SceneInfo::rules: rates the actions from the scene's own state_text. The goal is always to the
/// right, so "right" is rated 1 and "left" 0 (and "left" is the mistake an LLM might make).
llm::RuleAnswer rate_state(const std::string& state, const std::vector<std::string>& actions) {
  llm::RuleAnswer a;
  int length = 0, cell = 0, goal = 0;
  if (std::sscanf(state.c_str(), "Corridor of %d cells. Agent cell: %d. Goal cell: %d.", &length,
                  &cell, &goal) != 3) {
    a.error = "not a corridor state";
    return a;
  }
  a.reasoning = "The goal is " + std::to_string(goal - cell) + " cells to the right.";
  for (const auto& name : actions) {
    if (name == "right") {
      a.ratings.push_back(1.0f);
    } else if (name == "left") {
      a.plausible_wrong.push_back(static_cast<int>(a.ratings.size()));
      a.ratings.push_back(0.0f);
    } else {
      a.error = "unknown corridor action '" + name + "'";
    }
  }
  return a;
}
// --- end ---

// --- Step 4a: the env: tables, systems, spaces, finalize ---
/// Beside BatchEnv's core it offers the capabilities counts and the LLM ask for (StateKeys,
/// StateTexts; engine/capabilities.hpp).
class CorridorEnv final : public BatchEnv, public StateKeys, public StateTexts {
 public:
  CorridorEnv(const Config& config, int num_envs, Executor& exec)
      : BatchEnv(num_envs, exec, config.max_episode_steps), cfg_(config) {
    // Shared entities: the cells, stored once for every env.
    cells_ = world().create_shared_table<Cell>("cells", cfg_.length);
    world().column<Cell>(cells_)[static_cast<size_t>(cfg_.length - 1)].goal = 1;
    // Per-env entities: one agent per env, all envs' agents in one table.
    agents_ = world().create_table<Position>("agents", 1);
    add_systems();

    TaskInfo task;
    task.scene = "corridor";  // SceneInfo::name: the run layer finds the SceneInfo by it
    task.variant = "default";
    task.goal = "A corridor of " + std::to_string(cfg_.length) +
                " cells. 'left' moves the agent one cell left (not past cell 0), 'right' one cell "
                "right. Reaching the last cell gives +1 and ends the episode.";
    task.action_names = {"left", "right"};
    task.worst_return = 0, task.optimal_return = 1;  // normalized_return: the goal's +1 is 1
    finalize(Space::box({1}, 0.0f, 1.0f, {"cell"}), Space::discrete(2, {"left", "right"}),
             std::move(task));
    offer<StateKeys>(this);
    offer<StateTexts>(this);
  }
  // --- end ---

  // --- Step 4b: what the trainer and the LLM ask of the env ---
  bool is_success(int, double ret) const override { return ret > 0.5; }
  void state_keys(std::span<uint64_t> out) const override {
    const auto pos = world().column<Position>(agents_);
    for (size_t i = 0; i < out.size(); ++i) out[i] = static_cast<uint64_t>(pos[i].cell);
  }
  std::string state_text(int env) const override {
    return "Corridor of " + std::to_string(cfg_.length) +
           " cells. Agent cell: " + std::to_string(cell(env)) +
           ". Goal cell: " + std::to_string(cfg_.length - 1) + ".";
  }
  int cell(int env) const {
    return world().column<Position>(agents_)[static_cast<size_t>(env)].cell;
  }
  // --- end ---

 private:
  // --- Step 4c: the systems ---
  // move -> {reward_done, observe} side by side -> the engine's time_limit -> auto_reset.
  void add_systems() {
    const int n = cfg_.length;
    const double slip = cfg_.slip;
    // move: 0 = left (clamped at cell 0), 1 = right; a move fails with probability `slip`.
    schedule().add(SystemDesc{
        .name = "move",
        .reads = ids<Action>(),
        .writes = ids<Position, Pcg32>(),
        .fn =
            [this, n, slip](int b, int e) {
              Position* pos = world().column<Position>(agents_).data();
              Pcg32* rng = rngs().data();
              const Action* act = actions().data();
              for (int i = b; i < e; ++i) {
                if (slip > 0 && rng[i].uniform_double() < slip) continue;
                pos[i].cell = std::clamp(pos[i].cell + (act[i].value == 1 ? 1 : -1), 0, n - 1);
              }
            },
    });
    // reward_done: +1 and the episode's end on the goal cell.
    schedule().add(SystemDesc{
        .name = "reward_done",
        .reads = ids<Position, Cell>(),
        .writes = ids<RewardBuffer, DoneBuffer>(),
        .fn =
            [this](int b, int e) {
              const World& w = std::as_const(world());
              const Position* pos = w.column<Position>(agents_).data();
              const Cell* cells = w.column<Cell>(cells_).data();
              float* rew = reward_buffer().data();
              uint8_t* term = terminated_buffer().data();
              for (int i = b; i < e; ++i) {
                const bool goal = cells[pos[i].cell].goal != 0;
                rew[i] = goal ? 1.0f : 0.0f;
                term[i] = static_cast<uint8_t>(goal);
              }
            },
    });
    // observe: the agent's cell / (length - 1).
    const float inv = 1.0f / static_cast<float>(n - 1);
    schedule().add(SystemDesc{
        .name = "observe",
        .reads = ids<Position>(),
        .writes = ids<ObservationBuffer>(),
        .fn =
            [this, inv](int b, int e) {
              const Position* pos = std::as_const(world()).column<Position>(agents_).data();
              float* obs = obs_buffer().data();
              for (int i = b; i < e; ++i) obs[i] = static_cast<float>(pos[i].cell) * inv;
            },
    });
  }
  // --- end ---

  // --- Step 4d: reset ---
  /// Env `env`'s start state, drawn from its own stream: a random cell short of the goal.
  void reset_env(int env, Pcg32& rng) override {
    const int start = static_cast<int>(rng.below(static_cast<uint32_t>(cfg_.length - 1)));
    world().column<Position>(agents_)[static_cast<size_t>(env)].cell = start;
    obs_row(env)[0] = static_cast<float>(start) / static_cast<float>(cfg_.length - 1);
  }

  Config cfg_;
  TableId cells_ = 0, agents_ = 0;
};
// --- end ---

// --- Step 5: the registry entry ---
const SceneInfo& scene_info() {
  static const SceneInfo info = [] {
    SceneInfo i;
    i.name = "corridor";
    i.summary = "a one-dimensional corridor: walk right to the goal";
    i.flags = flag_table().flags();
    i.train_defaults = {{"ppo", {{"rollout_steps", 32}}}};
    i.make = [](const SceneArgs& args, int num_envs, Executor& exec) -> std::unique_ptr<VecEnv> {
      return std::make_unique<CorridorEnv>(parse_config(args), num_envs, exec);
    };
    // Optimal play: always right (a scene whose best action depends on the state reads it from
    // the env, as DeepSea's oracle does through dynamic_cast).
    i.oracle = [](const VecEnv&, int) -> int32_t { return 1; };
    i.rules = [](const SceneArgs&) -> llm::TaskRules { return rate_state; };
    i.revision = "1";
    return i;
  }();
  return info;
}
// --- end ---

}  // namespace ige::corridor

// --- Step 7: tests ---
using namespace ige;
using corridor::Config;
using corridor::CorridorEnv;

namespace {
std::vector<std::string> stage_names(Schedule& s, size_t k) {
  std::vector<std::string> out;
  for (int i : s.stages()[k]) out.push_back(s.systems()[static_cast<size_t>(i)].name);
  return out;
}
}  // namespace

TEST_CASE("corridor: spaces, buffer shapes and the schedule's stages") {
  Executor exec(1);
  CorridorEnv env(Config{}, 8, exec);
  CHECK(env.observation_space().kind == Space::Kind::kBox);
  CHECK(env.observation_space().shape == std::vector<int>{1});
  CHECK(env.obs_dim() == 1);
  CHECK(env.action_space().kind == Space::Kind::kDiscrete);
  CHECK(env.action_space().n == 2);
  CHECK(env.task().action_names == std::vector<std::string>{"left", "right"});
  env.reset(3);
  CHECK(env.observations().size() == 8);
  CHECK(env.final_observations().size() == 8);
  CHECK(env.rewards().size() == 8);
  CHECK(env.terminated().size() == 8);
  CHECK(env.truncated().size() == 8);
  for (int i = 0; i < 8; ++i) {
    CHECK(env.cell(i) < 4);  // never starts on the goal
    CHECK(env.observations()[static_cast<size_t>(i)] == static_cast<float>(env.cell(i)) / 4.0f);
  }
  // Conflicting systems go to later stages, readers of the same data share one; the engine's
  // two systems come last (auto_reset is exclusive: a stage of its own).
  Schedule& s = env.schedule();
  REQUIRE(s.stages().size() == 4);
  CHECK(stage_names(s, 0) == std::vector<std::string>{"move"});
  CHECK(stage_names(s, 1) == std::vector<std::string>{"reward_done", "observe"});
  CHECK(stage_names(s, 2) == std::vector<std::string>{"time_limit"});
  CHECK(stage_names(s, 3) == std::vector<std::string>{"auto_reset"});
  CHECK(s.fused());  // every system is env-local: one parallel pass per step
  std::vector<int> before(8);
  for (int i = 0; i < 8; ++i) before[static_cast<size_t>(i)] = env.cell(i);
  env.step(std::vector<int32_t>(8, 0));  // left everywhere
  for (int i = 0; i < 8; ++i) CHECK(env.cell(i) == std::max(0, before[static_cast<size_t>(i)] - 1));
}

TEST_CASE("corridor: a finished episode resets in the same step; the time limit truncates") {
  Executor exec(1);
  Config c;
  c.length = 4;
  constexpr int kEnvs = 16;
  CorridorEnv env(c, kEnvs, exec);
  env.reset(7);
  // Steps left to the goal per env, from its start; right everywhere reaches it in that many.
  std::vector<int> to_go(kEnvs);
  for (int i = 0; i < kEnvs; ++i) to_go[static_cast<size_t>(i)] = c.length - 1 - env.cell(i);
  const std::vector<int32_t> right(kEnvs, 1);
  int finished = 0;
  for (int step = 1; step <= 10; ++step) {
    env.step(right);
    for (int i = 0; i < kEnvs; ++i) {
      const size_t u = static_cast<size_t>(i);
      const bool ends = --to_go[u] == 0;
      CHECK(env.terminated()[u] == (ends ? 1 : 0));
      CHECK(env.truncated()[u] == 0);
      CHECK(env.rewards()[u] == (ends ? 1.0f : 0.0f));
      if (!ends) continue;
      ++finished;
      CHECK(env.final_observations()[u] == 1.0f);  // the goal cell, kept
      CHECK(env.observations()[u] < 1.0f);         // already the next episode's start
      CHECK(env.is_success(i, env.rewards()[u]));
      to_go[u] = c.length - 1 - env.cell(i);
    }
  }
  CHECK(finished >= kEnvs);  // every env reached the goal at least once

  c.max_episode_steps = 3;
  CorridorEnv lim(c, 4, exec);
  lim.reset(1);
  CHECK(lim.task().max_episode_steps == 3);
  const std::vector<int32_t> left(4, 0);
  for (int step = 1; step <= 3; ++step) {
    lim.step(left);
    for (size_t u = 0; u < 4; ++u) {
      CHECK(lim.truncated()[u] == (step == 3 ? 1 : 0));
      CHECK(lim.terminated()[u] == 0);
    }
  }
}

TEST_CASE("corridor: the same state hash on 1 and 2 threads, and for a split batch") {
  Config c;
  c.length = 9;
  c.slip = 0.3;
  c.max_episode_steps = 20;
  constexpr int kEnvs = 1000;  // over twice the systems' default grain of 64: 2 threads split it
  auto run = [&](int threads, uint64_t seed) {
    Executor exec(threads);
    CorridorEnv env(c, kEnvs, exec);
    env.reset(seed);
    std::vector<int32_t> a(kEnvs);
    Pcg32 r = Pcg32::from(5, 6);
    for (int s = 0; s < 100; ++s) {
      for (auto& x : a) x = static_cast<int32_t>(r.next_u32() & 1);
      env.step(a);
    }
    return env.state_hash();
  };
  const uint64_t one = run(1, 11);
  CHECK(one == run(2, 11));
  CHECK(one != run(1, 12));  // the hash sees the state

  // Envs [10, 15) of 20 made on their own (set_first_env, as an MPI rank makes its share) step
  // as those envs of the whole batch: the streams are seeded by the global env index.
  Executor exec(1);
  CorridorEnv whole(c, 20, exec), part(c, 5, exec);
  part.set_first_env(10);
  whole.reset(4);
  part.reset(4);
  std::vector<int32_t> a(20);
  Pcg32 r = Pcg32::from(7, 8);
  for (int s = 0; s < 40; ++s) {
    for (auto& x : a) x = static_cast<int32_t>(r.next_u32() & 1);
    whole.step(a);
    part.step(std::span<const int32_t>(a).subspan(10, 5));
    for (int j = 0; j < 5; ++j) CHECK(part.cell(j) == whole.cell(10 + j));
  }
}

TEST_CASE("corridor: a snapshot restores every state; the offline rules read state_text") {
  Config c;
  c.slip = 0.5;
  Executor exec(1);
  CorridorEnv env(c, 32, exec), copy(c, 32, exec);
  CHECK(env.capability<Snapshots>() != nullptr);  // the World and the step outputs hold it all
  env.reset(2);
  const std::vector<int32_t> right(32, 1);
  for (int s = 0; s < 3; ++s) env.step(right);
  ByteWriter w;
  env.save_state(w);
  ByteReader rd(w.data(), "the corridor snapshot");
  copy.load_state(rd);
  CHECK(rd.at_end());
  CHECK(copy.state_hash() == env.state_hash());
  for (int s = 0; s < 5; ++s) {
    env.step(right);
    copy.step(right);
  }
  CHECK(copy.state_hash() == env.state_hash());  // the restored env steps on as the saved one

  std::vector<uint64_t> keys(32);
  env.state_keys(keys);
  for (int i = 0; i < 32; ++i)
    CHECK(keys[static_cast<size_t>(i)] == static_cast<uint64_t>(env.cell(i)));
  const TaskInfo& task = env.task();
  REQUIRE(static_cast<bool>(corridor::scene_info().rules));
  const llm::TaskRules rules = corridor::scene_info().rules({});
  llm::RuleAnswer a = rules(env.state_text(0), task.action_names);
  CHECK(a.error.empty());
  CHECK(a.ratings == std::vector<float>{0.0f, 1.0f});
  CHECK(a.plausible_wrong == std::vector<int>{0});
  CHECK_FALSE(rules("Grid size: 8 x 8.", task.action_names).error.empty());
  CHECK_FALSE(rules(env.state_text(0), {"up"}).error.empty());
}

TEST_CASE("corridor: its SceneInfo makes it from flags, refuses bad ones; its oracle solves it") {
  const SceneInfo& info = corridor::scene_info();
  CHECK(info.name == "corridor");
  CHECK(info.train_defaults.is_object());
  CHECK_FALSE(info.revision.empty());
  for (const auto& f : info.flags) {
    CHECK_FALSE(f.help.empty());
    CHECK_FALSE(f.default_value.empty());
  }
  Executor exec(1);
  auto env = info.make({{"length", "6"}, {"max-steps", "50"}}, 4, exec);
  CHECK(env->task().scene == info.name);
  CHECK(env->task().max_episode_steps == 50);
  CHECK_THROWS_WITH_AS(info.make({{"length", "1"}}, 1, exec), doctest::Contains("--length"),
                       UsageError);
  CHECK_THROWS_WITH_AS(info.make({{"slip", "x"}}, 1, exec), doctest::Contains("--slip"),
                       UsageError);
  // The registry's flag check works on any SceneInfo (make_env runs it before make).
  CHECK_NOTHROW(check_scene_args(info, {{"length", "6"}}));
  CHECK_THROWS_WITH_AS(check_scene_args(info, {{"bogus", "1"}}),
                       doctest::Contains("--bogus is not a flag of --scene corridor"), UsageError);
  // Not in this build's registry: that takes the scenes/registry.cpp entry (the page's step 6).
  CHECK(find_scene("corridor") == nullptr);

  // The oracle: every env's first episode ends at the goal with return 1.
  REQUIRE(static_cast<bool>(info.oracle));
  env->reset(9);
  std::vector<double> ret(4, 0.0);
  std::vector<int> done(4, 0);
  std::vector<int32_t> a(4);
  for (int s = 0; s < 10; ++s) {
    for (int i = 0; i < 4; ++i) a[static_cast<size_t>(i)] = info.oracle(*env, i);
    env->step(a);
    for (size_t u = 0; u < 4; ++u) {
      if (done[u]) continue;
      ret[u] += env->rewards()[u];
      if (env->terminated()[u] || env->truncated()[u]) {
        done[u] = 1;
        CHECK(env->terminated()[u] == 1);
        CHECK(env->is_success(static_cast<int>(u), ret[u]));
        CHECK(env->normalized_return(ret[u]) == 1.0);
      }
    }
  }
  CHECK(std::count(done.begin(), done.end(), 1) == 4);
}
// --- end ---
