#include "engine/vecenv.hpp"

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

void VecEnv::save_state(ByteWriter&) const {
  throw UsageError(snapshot_unsupported());
}

void VecEnv::load_state(ByteReader&) {
  throw UsageError(snapshot_unsupported());
}

std::vector<std::string> VecEnv::state_texts(std::span<const int> envs) const {
  std::vector<std::string> out;
  out.reserve(envs.size());
  for (int i : envs) out.push_back(state_text(i));
  return out;
}

void VecEnv::named_actions(std::span<int32_t> out) const {
  const size_t a = task().action_names.size();
  for (size_t k = 0; k < out.size(); ++k) out[k] = static_cast<int32_t>(k % a);
}

void VecEnv::set_first_env(int first) {
  if (first != 0)
    throw UsageError("this env (scene " + task().scene +
                     ") cannot be split over processes: it has no global env index");
}

}  // namespace ige
