#include "trainers/llm_policy.hpp"

#include <vector>

#include "systems/llm/rating_service.hpp"

namespace ige::train {

EvalResult evaluate_llm_argmax(VecEnv& env, llm::RatingService& ratings, uint64_t seed,
                               Executor& exec) {
  const int n = env.num_envs(), a = ratings.num_actions();
  std::vector<uint64_t> keys(static_cast<size_t>(n));
  std::vector<float> r(static_cast<size_t>(n) * a);
  std::vector<uint8_t> found(static_cast<size_t>(n));
  std::vector<int32_t> named(static_cast<size_t>(n) * a);  // the env's NamedActions
  const StateKeys& states = require<StateKeys>(env, "the LLM policy");
  const NamedActions* per_state = env.capability<NamedActions>();
  std::vector<Pcg32> rng;
  for (int i = 0; i < n; ++i) rng.push_back(Pcg32::from(seed ^ 0x11A46A, static_cast<uint64_t>(i)));
  return evaluate_episodes(env, seed, [&](std::span<int32_t> act) {
    states.state_keys(keys);
    ratings.lookup(env, keys, exec, r, found);
    if (per_state)
      per_state->named_actions(named);
    else  // action_names[j] is index j
      for (size_t k = 0; k < named.size(); ++k)
        named[k] = static_cast<int32_t>(k % static_cast<size_t>(a));
    for (int i = 0; i < n; ++i) {
      const float* ri = r.data() + static_cast<size_t>(i) * a;
      float best = -1;
      int ties = 0, pick = 0;
      for (int k = 0; k < a; ++k) {
        float v = found[static_cast<size_t>(i)] ? ri[k] : 0.0f;
        if (v > best) {
          best = v, ties = 1, pick = k;
        } else if (v == best &&
                   rng[static_cast<size_t>(i)].below(static_cast<uint32_t>(++ties)) == 0) {
          pick = k;  // reservoir choice: each tied action with equal chance
        }
      }
      act[static_cast<size_t>(i)] = named[static_cast<size_t>(i) * a + pick];
    }
  });
}

}  // namespace ige::train
