#include "trainers/evaluate.hpp"

#include <vector>

namespace ige::train {

EvalResult evaluate_episodes(VecEnv& env, uint64_t seed,
                             const std::function<void(std::span<int32_t>)>& choose) {
  const int n = env.num_envs();
  env.reset(seed);
  std::vector<int32_t> act(static_cast<size_t>(n));
  std::vector<double> ret(static_cast<size_t>(n), 0.0);
  std::vector<uint8_t> finished(static_cast<size_t>(n), 0);
  double sum = 0, succ = 0, prog = 0;
  int done_count = 0;
  const int max_t = env.task().max_episode_steps > 0 ? env.task().max_episode_steps + 1 : 100000;
  for (int t = 0; t < max_t && done_count < n; ++t) {
    choose(act);
    env.step(act);
    auto rew = env.rewards();
    auto term = env.terminated(), trunc = env.truncated();
    for (size_t i = 0; i < static_cast<size_t>(n); ++i) {
      if (finished[i]) continue;
      ret[i] += rew[i];
      if (term[i] | trunc[i]) {
        finished[i] = 1;
        ++done_count;
        sum += env.normalized_return(ret[i]);
        succ += env.is_success(static_cast<int>(i), ret[i]) ? 1 : 0;
        prog += env.progress(static_cast<int>(i));  // NaN when the scene has none
      }
    }
  }
  for (size_t i = 0; i < static_cast<size_t>(n); ++i)
    if (!finished[i]) {
      sum += env.normalized_return(ret[i]);
      prog += env.progress(static_cast<int>(i));  // the episode so far
    }
  EvalResult r;
  r.episodes = n;
  r.mean_return = sum / n;
  r.success = succ / n;
  r.progress = prog / n;
  return r;
}

namespace {
// The policy's episodes on `env` (evaluate_episodes), `pick` turning each step's logits [n x a]
// into actions.
EvalResult evaluate_policy(
    const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec, int chunk_rows,
    const std::function<void(std::span<const float> logits, std::span<int32_t> act)>& pick) {
  const int n = env.num_envs(), d = static_cast<int>(env.obs_dim()), a = ac.num_actions;
  FloatVec obs(static_cast<size_t>(n) * d), logits(static_cast<size_t>(n) * a), vals;
  ForwardWork work;
  return evaluate_episodes(env, seed, [&](std::span<int32_t> act) {
    ac.normalize(env.observations(), static_cast<size_t>(n), obs);
    forward_batch(ac, obs, n, chunk_rows, exec, work, logits, vals, false);
    pick(logits, act);
  });
}
}  // namespace

EvalResult evaluate_greedy(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                           int chunk_rows) {
  const int n = env.num_envs(), a = ac.num_actions;
  return evaluate_policy(ac, env, seed, exec, chunk_rows,
                         [&](std::span<const float> logits, std::span<int32_t> act) {
                           greedy_actions(logits, n, a, act);
                         });
}

EvalResult evaluate_sampled(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                            int chunk_rows) {
  const size_t a = static_cast<size_t>(ac.num_actions);
  std::vector<Pcg32> rng;
  for (int i = 0; i < env.num_envs(); ++i)
    rng.push_back(Pcg32::from(seed ^ 0x5A3D1E0F2C4B6A79ull, static_cast<uint64_t>(i)));
  return evaluate_policy(
      ac, env, seed, exec, chunk_rows, [&](std::span<const float> logits, std::span<int32_t> act) {
        for (size_t u = 0; u < act.size(); ++u) {
          float logp = 0;
          act[u] = sample_softmax(logits.data() + u * a, ac.num_actions, rng[u].uniform(), &logp);
        }
      });
}

}  // namespace ige::train
