#pragma once
/// What a training run measures: the seconds of each part, an evaluation's result, one row of
/// metrics.csv per evaluation and one UpdateStats per PPO update (runner/metrics.hpp names their
/// columns).
#include <chrono>
#include <cstdint>
#include <limits>

namespace ige::train {

/// Seconds spent in each part of training.
struct TimeShares {
  double env = 0, inference = 0, update = 0, llm = 0, intrinsic = 0, eval = 0, total = 0;
};

/// The clock of TimeShares, and the seconds since t0 on it.
using Clock = std::chrono::steady_clock;
inline double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct EvalResult {
  double mean_return = 0;  ///< mean normalised extrinsic return over the eval episodes
  double success = 0;      ///< share of eval episodes that reached the goal
  /// Mean partial progress (VecEnv::progress) over the eval episodes; NaN when the scene does
  /// not measure it.
  double progress = 0;
  int episodes = 0;
};

/// One row of metrics.csv.
struct MetricsRow {
  int64_t env_steps = 0;
  double wall_s = 0, sps = 0, eval_return = 0, eval_success = 0, train_return = 0;
  /// The same evaluation episodes with actions sampled from the policy (the paper's curves);
  /// NaN when TrainConfig::eval_sample is off.
  double eval_return_sample = 0, eval_success_sample = 0;
  double intrinsic_mean = 0, w_i = 0;
  /// Mean partial progress (VecEnv::progress) of the greedy and of the sampled episodes; NaN
  /// when the scene does not measure it (or the sampled evaluation is off).
  double eval_progress = 0, eval_progress_sample = 0;
  int64_t llm_queries = 0, dict_hits = 0, dict_size = 0;
};

/// What one PPO update measured (CleanRL's logged quantities). The loss terms are means over
/// every minibatch sample of every epoch as the gradient saw it (the weights before that
/// minibatch's Adam step, the advantage normalised as used). Each gradient chunk sums its samples
/// in double and the chunk sums are added in chunk order, so 1 and N threads give the same bits;
/// under split_updates_over each rank's chunk sums are gathered (one allgather an update) and
/// added in the same order, so R ranks give one process's bits too. Computed only while
/// Hooks::on_update_stats is set, and under split_updates_over always (the gather is a collective:
/// a hook on rank 0 alone is fine). Neither changes the training.
struct UpdateStats {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  /// 1-based index of the update just done, counted from the run's start (a resumed run too).
  int64_t update = 0;
  /// Env steps after it (env_steps()).
  int64_t env_steps = 0;
  /// Mean clipped surrogate max(-A r, -A clip(r, 1 - c, 1 + c)), r = pi(a) / pi_old(a).
  double policy_loss = 0;
  /// Mean value loss of the first (extrinsic; with one head the only) head,
  /// 0.5 max((v - R)^2, (v_c - R)^2) (0.5 (v - R)^2 without clip_value), without vf_coef.
  double value_loss = 0;
  /// The same of the intrinsic head (ppo.intrinsic_head); NaN with one head.
  double value_loss_intrinsic = kNaN;
  /// Mean entropy of the policy, in nats.
  double entropy = 0;
  /// Mean (r - 1) - log r (Schulman's k3, CleanRL's approx_kl) of the gradient's float r and
  /// log r, summed in double: >= 0 but for rounding (about 1e-8 where r is near 1).
  double approx_kl = 0;
  /// Share of the samples with |r - 1| > clip (the float r of the gradient).
  double clip_fraction = 0;
  /// 1 - Var(R - V_old) / Var(R) over the rollout's rows, first head (R its GAE return, V_old
  /// the value at collection); NaN when Var(R) = 0.
  double explained_variance = kNaN;
  /// Adam's step size in this update (the annealed value, as the float used).
  double learning_rate = 0;
  /// The rollout's env steps / wall seconds of its collect and update (evaluation aside).
  double sps = 0;
  /// Mean return of the training episodes that ended in this update's rollout, normalised as
  /// MetricsRow::train_return (VecEnv::normalized_return of the extrinsic return since the
  /// episode's reset, steps before the rollout included); NaN when none ended.
  double episode_return = kNaN;
  /// Their mean length: env steps from the episode's reset to its end, that step included
  /// (stagger steps and earlier rollouts' steps count); NaN when none ended.
  double episode_length = kNaN;
  /// How many training episodes ended in this update's rollout (terminated or truncated).
  int64_t episodes = 0;
};

}  // namespace ige::train
