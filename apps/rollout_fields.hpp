#pragma once
#include <nlohmann/json.hpp>

#include "engine/vecenv.hpp"

namespace ige::app {
/// Adds the scene's own per-step fields (deepsea: row, col, bad_episode) to a rollout row.
void add_rollout_fields(const VecEnv& env, int i, nlohmann::json& row);
}  // namespace ige::app
