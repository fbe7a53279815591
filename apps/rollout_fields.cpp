#include "apps/rollout_fields.hpp"

#include "scenes/deepsea/deepsea.hpp"

namespace ige::app {

void add_rollout_fields(const VecEnv& env, int i, nlohmann::json& row) {
  if (const auto* ds = dynamic_cast<const deepsea::DeepSeaEnv*>(&env)) {
    comp::GridPosition p = ds->position_after_step(i);
    row["row"] = p.row;
    row["col"] = p.col;
    if (ds->config().variant == deepsea::Variant::kBsuite)
      row["bad_episode"] = ds->bad_episode_after_step(i);
  }
}

}  // namespace ige::app
