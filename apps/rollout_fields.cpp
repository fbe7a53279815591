#include "apps/rollout_fields.hpp"

#include "scenes/deepsea/deepsea.hpp"
#if __has_include("scenes/roman/roman_env.hpp")
#define IGE_ROLLOUT_ROMAN 1
#include "scenes/roman/roman_env.hpp"
#endif

namespace ige::app {

void add_rollout_fields(const VecEnv& env, int i, nlohmann::json& row) {
  if (const auto* ds = dynamic_cast<const deepsea::DeepSeaEnv*>(&env)) {
    comp::GridPosition p = ds->position_after_step(i);
    row["row"] = p.row;
    row["col"] = p.col;
    if (ds->config().variant == deepsea::Variant::kBsuite)
      row["bad_episode"] = ds->bad_episode_after_step(i);
  }
#ifdef IGE_ROLLOUT_ROMAN
  if (const auto* re = dynamic_cast<const roman::RomanEnv*>(&env)) {
    // The state the step ended in (before an auto-reset): skill, OI states, visible objects.
    row["skill"] = roman::skill_name(re->skill_after_step(i));
    const comp::ObjectsOfInterest& oi = re->oi_after_step(i);
    nlohmann::json o = nlohmann::json::object();
    for (int k = 0; k < roman::kNumOi; ++k) o[roman::oi_name(k)] = roman::oi_bit(oi, k) != 0;
    row["oi"] = o;
    nlohmann::json vis = nlohmann::json::array();
    const comp::Perception& per = re->perception_after_step(i);
    for (int k = 0; k < comp::kNumPerceived; ++k)
      if (per.visible[k]) vis.push_back(roman::perceived_name(k));
    row["visible"] = vis;
    // What the skills perceive: the filtered camera estimate of each anchor (m).
    nlohmann::json est = nlohmann::json::object();
    for (int k = 0; k < comp::kNumPerceived; ++k)
      est[roman::perceived_name(k)] = {per.pos[k][0], per.pos[k][1], per.pos[k][2]};
    row["perceived_pos"] = est;
    // The gating observation exactly as the policy sees it (the last one of a finished episode).
    const size_t d = env.observation_space().flat_size(), u = static_cast<size_t>(i);
    const bool done = env.terminated()[u] || env.truncated()[u];
    auto obs = (done ? env.final_observations() : env.observations()).subspan(u * d, d);
    row["obs"] = std::vector<float>(obs.begin(), obs.end());
    // The true anchor positions (m); not on an episode's last step (the env has reset by then).
    if (!done) {
      float pos[comp::kNumPerceived][3];
      re->true_positions(i, pos);
      nlohmann::json tp = nlohmann::json::object();
      for (int k = 0; k < comp::kNumPerceived; ++k)
        tp[roman::perceived_name(k)] = {pos[k][0], pos[k][1], pos[k][2]};
      row["true_pos"] = tp;
    }
  }
#endif
}

}  // namespace ige::app
