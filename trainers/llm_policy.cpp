#include "trainers/llm_policy.hpp"

#include <vector>

#include "systems/llm/rating_service.hpp"

namespace ige::train {

EvalResult evaluate_llm_argmax(VecEnv& env, llm::RatingService& ratings, uint64_t seed,
                               Executor& exec) {
  const int n = env.num_envs(), a = ratings.num_actions();
  env.reset(seed);
  std::vector<uint64_t> keys(static_cast<size_t>(n));
  std::vector<float> r(static_cast<size_t>(n) * a);
  std::vector<uint8_t> found(static_cast<size_t>(n)), finished(static_cast<size_t>(n), 0);
  std::vector<int32_t> act(static_cast<size_t>(n));
  std::vector<double> ret(static_cast<size_t>(n), 0.0);
  std::vector<Pcg32> rng;
  for (int i = 0; i < n; ++i) rng.push_back(Pcg32::from(seed ^ 0x11A46A, static_cast<uint64_t>(i)));
  EvalResult out;
  double sum = 0, succ = 0;
  int done_count = 0;
  const int max_t = env.task().max_episode_steps > 0 ? env.task().max_episode_steps + 1 : 100000;
  for (int t = 0; t < max_t && done_count < n; ++t) {
    env.state_keys(keys);
    ratings.lookup(env, keys, exec, r, found);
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
      act[static_cast<size_t>(i)] = pick;
    }
    env.step(act);
    auto rew = env.rewards();
    auto term = env.terminated(), trunc = env.truncated();
    for (int i = 0; i < n; ++i) {
      if (finished[static_cast<size_t>(i)]) continue;
      ret[static_cast<size_t>(i)] += rew[static_cast<size_t>(i)];
      if (term[static_cast<size_t>(i)] | trunc[static_cast<size_t>(i)]) {
        finished[static_cast<size_t>(i)] = 1;
        ++done_count;
        sum += env.normalized_return(ret[static_cast<size_t>(i)]);
        succ += env.is_success(ret[static_cast<size_t>(i)]) ? 1 : 0;
      }
    }
  }
  for (int i = 0; i < n; ++i)
    if (!finished[static_cast<size_t>(i)])
      sum += env.normalized_return(ret[static_cast<size_t>(i)]);
  out.episodes = n;
  out.mean_return = sum / n;
  out.success = succ / n;
  return out;
}

}  // namespace ige::train
