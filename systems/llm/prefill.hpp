#pragma once
/// Prefill: rate every reachable state up front. States are found breadth first by replaying
/// action prefixes from reset (a vector env of frontier x actions instances per depth), with
/// states told apart by VecEnv::state_keys; exact for scenes whose reset and steps are
/// deterministic (DeepSea), a sample of what is reachable otherwise.
#include <cstdint>
#include <functional>
#include <memory>

#include "engine/vecenv.hpp"
#include "systems/llm/rating_service.hpp"

namespace ige::llm {

struct PrefillResult {
  int64_t states_found = 0;  ///< distinct reachable states visited
  int64_t states_rated = 0;  ///< of them, new in the dictionary
  int depth = 0;             ///< deepest level explored
  bool truncated = false;    ///< stopped at max_states
};

using EnvFactory = std::function<std::unique_ptr<VecEnv>(int num_envs)>;

/// `on_depth` (optional): called after every depth level with the counts so far (progress).
PrefillResult prefill(const EnvFactory& make, RatingService& ratings, uint64_t seed,
                      int64_t max_states,
                      const std::function<void(const PrefillResult&)>& on_depth = nullptr);

}  // namespace ige::llm
