#include "engine/vecenv.hpp"

#include <algorithm>

#include "engine/error.hpp"

namespace ige {

std::string VecEnv::check_actions(std::span<const int32_t> actions) const {
  const Space& a = action_space();
  if (actions.size() != static_cast<size_t>(num_envs()))
    return "expected " + std::to_string(num_envs()) + " actions, got " +
           std::to_string(actions.size());
  for (size_t i = 0; i < actions.size(); ++i)
    if (actions[i] < 0 || actions[i] >= a.n)
      return "action " + std::to_string(actions[i]) + " of env " + std::to_string(i) +
             " is outside the action space 0.." + std::to_string(a.n - 1);
  return {};
}

double VecEnv::normalized_return(double ret) const {
  const double worst = task().worst_return, best = task().optimal_return;
  if (best <= worst) return ret >= best ? 1.0 : 0.0;
  return std::clamp((ret - worst) / (best - worst), 0.0, 1.0);
}

void missing_capability(const VecEnv& env, std::string_view capability, std::string_view what_for) {
  throw UsageError("--scene " + env.task().scene + " has no " + std::string(capability) +
                   ", which " + std::string(what_for) + " needs");
}

}  // namespace ige
