#pragma once
/// `ige bench train`: whole-training throughput (env + inference + updates + LLM look-ups) of
/// batched PPO on a scene, with the share of time in each part, and the env alone stepped with
/// random actions in the same process as the baseline (ratio = training / env alone).
#include <string>

#include "scenes/scene_args.hpp"
#include "trainers/config.hpp"

namespace ige::bench {

struct TrainBenchResult {
  double env_steps_per_s = 0;       ///< whole training
  double env_only_steps_per_s = 0;  ///< the same env and batch, random actions, nothing else
  double ratio = 0;
  long long env_steps = 0;
  double wall_s = 0;
  double share_env = 0, share_inference = 0, share_update = 0, share_llm = 0, share_intrinsic = 0,
         share_other = 0;
  long long llm_queries = 0, dict_size = 0;
};

/// Trains with `config` (no evaluation; the LLM dictionary in a temporary file that is removed).
TrainBenchResult bench_train(const std::string& scene, const SceneArgs& args,
                             const train::TrainConfig& config);

}  // namespace ige::bench
