#pragma once
// What the trainer tests share: a small config, a temporary folder, and a short DeepSea run.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/executor.hpp"
#include "scenes/deepsea/deepsea.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/config.hpp"
#include "trainers/intrinsic.hpp"
#include "trainers/ppo.hpp"
#include "trainers/ratings.hpp"

namespace ige::train::test {

// The DeepSea grain of the trainer tests (deepsea::Config::grain): small, so that 2 threads split
// a batch of a few hundred envs.
constexpr int kTestGrain = 256;

inline std::string tmp_dir(const std::string& name) {
  namespace fs = std::filesystem;
  fs::path p =
      fs::temp_directory_path() / ("ige-train-test-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

inline TrainConfig small_config(int envs, int64_t steps) {
  TrainConfig c;
  c.ppo.num_envs = envs;
  c.ppo.rollout_steps = 8;
  c.ppo.chunk_rows = 32;
  c.env_steps = steps;
  c.eval_envs = 4;
  c.evals = 3;
  return c;
}

// The rating service a DeepSea run of `method` needs (the offline rules), or null when it rates
// nothing.
inline std::unique_ptr<llm::RatingService> deepsea_ratings(const std::string& method,
                                                           const TrainConfig& c,
                                                           const VecEnv& env) {
  if (!method_uses_llm(method)) return nullptr;
  return make_rating_service(c.llm, env.task(), scene_rules("deepsea", {}), "", false, c.seed);
}

struct RunOut {
  std::vector<MetricsRow> history;
  std::vector<float> actor;
};

// A run of `method` on DeepSea `size` (paper variant) with `envs` envs on `threads` threads.
inline RunOut run(const std::string& method, int threads, int size, int64_t steps, int envs = 64,
                  const std::function<void(TrainConfig&)>& tweak = {}) {
  Executor exec(threads);
  TrainConfig c = small_config(envs, steps);
  c.intrinsic.method = method;
  c.threads = threads;
  if (tweak) tweak(c);
  SceneArgs a{{"size", std::to_string(size)}};
  // A small grain, so that 2 threads split the env step of a few hundred envs too.
  deepsea::Config dc = deepsea::parse_config(a);
  dc.grain = kTestGrain;
  auto env = std::make_unique<deepsea::DeepSeaEnv>(dc, c.ppo.num_envs, exec);
  auto eval = make_env("deepsea", a, c.eval_envs, exec);
  std::unique_ptr<llm::RatingService> svc = deepsea_ratings(method, c, *env);
  auto mods = make_modules(c, static_cast<int>(env->obs_dim()), env->action_space().n, svc.get());
  PpoTrainer t(*env, eval.get(), c, exec, std::move(mods), svc.get());
  t.train({});
  RunOut o;
  o.history = t.history();
  auto p = t.model().actor.params();
  o.actor.assign(p.begin(), p.end());
  return o;
}

}  // namespace ige::train::test
