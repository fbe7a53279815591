#include "trainers/rollout.hpp"

#include <cmath>

namespace ige::train {

RolloutBuffer::RolloutBuffer(int steps_, int envs, int dim, int actions_, int heads,
                             size_t num_modules, bool keep_observations, bool one_hot_observations)
    : steps(steps_), num_envs(envs), obs_dim(dim), num_actions(actions_), value_heads(heads) {
  const size_t n = static_cast<size_t>(rows()), h = static_cast<size_t>(heads);
  if (keep_observations && one_hot_observations) {
    hot.resize(n);
    next_hot.resize(n);
  } else if (keep_observations) {
    observations.resize(n * static_cast<size_t>(dim));
    next_observations.resize(n * static_cast<size_t>(dim));
  }
  actions.resize(n);
  logits.resize(n * static_cast<size_t>(actions_));
  log_probs.resize(n);
  values.resize(n * h);
  next_values.resize(static_cast<size_t>(envs) * h);
  dones.resize(n);
  extrinsic_rewards.resize(n);
  extrinsic_bootstrap.resize(n);
  bonuses.assign(num_modules, FloatVec(n, 0.0f));
  rewards.resize(n);
  advantages.resize(n);
  returns.resize(n * h);
  if (heads == 2) {
    intrinsic_bootstrap.resize(n);
    intrinsic_rewards.resize(n);
    intrinsic_advantages.resize(n);
  }
}

void RolloutBuffer::combine_rewards(std::span<const double> weights, double& intrinsic_sum) {
  const size_t n = static_cast<size_t>(rows());
  for (size_t k = 0; k < n; ++k) {
    double ri = 0;
    for (size_t m = 0; m < bonuses.size(); ++m) ri += weights[m] * bonuses[m][k];
    if (value_heads == 2) {
      rewards[k] = extrinsic_rewards[k] + extrinsic_bootstrap[k];
      intrinsic_rewards[k] = static_cast<float>(ri) + intrinsic_bootstrap[k];
    } else {
      rewards[k] = extrinsic_rewards[k] + extrinsic_bootstrap[k] + static_cast<float>(ri);
    }
    intrinsic_sum += ri;
  }
}

void RolloutBuffer::compute_advantages(const PpoConfig& ppo, Executor& exec) {
  const float lam = static_cast<float>(ppo.gae_lambda);
  const GaeRollout r{steps, num_envs, value_heads, values, next_values, dones};
  exec.parallel_for(num_envs, 256, [&](int b, int e) {
    gae(r, 0, rewards, static_cast<float>(ppo.gamma), lam, true, b, e, advantages, returns);
  });
  if (value_heads != 2) return;
  exec.parallel_for(num_envs, 256, [&](int b, int e) {
    gae(r, 1, intrinsic_rewards, static_cast<float>(ppo.gamma_intrinsic), lam,
        ppo.intrinsic_episodic, b, e, intrinsic_advantages, returns);
  });
  const float ce = static_cast<float>(ppo.adv_coef_extrinsic),
              ci = static_cast<float>(ppo.adv_coef_intrinsic);
  for (size_t k = 0; k < advantages.size(); ++k)
    advantages[k] = ce * advantages[k] + ci * intrinsic_advantages[k];
}

double RolloutBuffer::explained_variance() const {
  const size_t n = static_cast<size_t>(rows()), h = static_cast<size_t>(value_heads);
  double mr = 0, md = 0;
  for (size_t k = 0; k < n; ++k) {
    mr += returns[k * h];
    md += static_cast<double>(returns[k * h]) - values[k * h];
  }
  mr /= static_cast<double>(n), md /= static_cast<double>(n);
  double vr = 0, vd = 0;
  for (size_t k = 0; k < n; ++k) {
    const double er = returns[k * h] - mr,
                 ed = static_cast<double>(returns[k * h]) - values[k * h] - md;
    vr += er * er, vd += ed * ed;
  }
  return vr == 0 ? std::nan("") : 1.0 - vd / vr;
}

void gae(const GaeRollout& r, int head, std::span<const float> rew, float gamma, float lambda,
         bool episodic, int env_begin, int env_end, std::span<float> adv, std::span<float> ret) {
  const size_t h = static_cast<size_t>(r.heads), n = static_cast<size_t>(r.num_envs);
  for (int i = env_begin; i < env_end; ++i) {
    float g = 0;
    for (int t = r.steps - 1; t >= 0; --t) {
      const size_t k = static_cast<size_t>(t) * n + static_cast<size_t>(i);
      const size_t kv = k * h + static_cast<size_t>(head);
      const float nextv = t == r.steps - 1 ? r.next_values[static_cast<size_t>(i) * h + head]
                                           : r.values[kv + n * h];
      const float nonterm = episodic && r.done[k] ? 0.0f : 1.0f;
      const float delta = rew[k] + gamma * nextv * nonterm - r.values[kv];
      g = delta + gamma * lambda * nonterm * g;
      adv[k] = g;
      ret[kv] = g + r.values[kv];
    }
  }
}

}  // namespace ige::train
