#pragma once
/// The rollout buffer: what PPO collects over `steps` x `num_envs` transitions and what GAE and
/// the update read, one named array each (CleanRL's obs, actions, logprobs, rewards, dones,
/// values), row t * num_envs + i (time-major). The networks' inputs are the observation
/// encoding's (trainers/encoding.hpp); the raw observations here are the intrinsic modules'.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "engine/executor.hpp"
#include "trainers/config.hpp"
#include "trainers/mlp.hpp"

namespace ige::train {

struct RolloutBuffer {
  int steps = 0, num_envs = 0, obs_dim = 0, num_actions = 0;
  /// Critic outputs per row: 1, or 2 (extrinsic first, then intrinsic: PpoConfig::intrinsic_head).
  int value_heads = 1;

  /// Raw s_t and s_{t+1} [rows x obs_dim] (s_{t+1} the final observation where the episode
  /// ended); filled only when an intrinsic module reads observations (`keep_observations`).
  FloatVec observations, next_observations;
  /// Instead of those, where the env's rows are one-hot and every module reads one-hot rows
  /// (`one_hot_observations`): the column of each row's 1 in s_t and s_{t+1} (-1: all 0).
  std::vector<int32_t> hot, next_hot;
  std::vector<int32_t> actions;
  FloatVec logits;             ///< [rows x num_actions] the actor's logits at collection
  FloatVec log_probs;          ///< log pi_old(a_t | s_t)
  FloatVec values;             ///< [rows x value_heads] the critic's heads at collection
  FloatVec next_values;        ///< [num_envs x value_heads] V(s_T), the bootstrap of the last step
  std::vector<uint8_t> dones;  ///< the step ended the episode (terminated or truncated)
  FloatVec extrinsic_rewards;  ///< r_e
  /// gamma V(final observation) where a time limit (not the task) ended the episode, else 0:
  /// a truncation is bootstrapped, not treated as an end. The intrinsic head's (two heads) uses
  /// gamma_intrinsic, and only when its return ends with the episode (intrinsic_episodic).
  FloatVec extrinsic_bootstrap, intrinsic_bootstrap;
  /// Each intrinsic module's bonus b_k per row (module order).
  std::vector<FloatVec> bonuses;
  /// What GAE reads: with one head, r_e + bootstrap + sum_k lambda_k w_k b_k; with two,
  /// r_e + bootstrap (rewards) and sum_k lambda_k w_k b_k + intrinsic bootstrap
  /// (intrinsic_rewards).
  FloatVec rewards, intrinsic_rewards;
  /// The advantage the update uses (with two heads adv_coef_extrinsic A_e + adv_coef_intrinsic
  /// A_i), and the intrinsic head's A_i.
  FloatVec advantages, intrinsic_advantages;
  FloatVec returns;  ///< [rows x value_heads] GAE returns A + V, per head

  RolloutBuffer() = default;
  RolloutBuffer(int steps, int num_envs, int obs_dim, int num_actions, int value_heads,
                size_t num_modules, bool keep_observations, bool one_hot_observations = false);
  int rows() const { return steps * num_envs; }
  size_t row(int t, int i) const {
    return static_cast<size_t>(t) * static_cast<size_t>(num_envs) + static_cast<size_t>(i);
  }

  /// Fills rewards (and intrinsic_rewards) from the extrinsic rewards, the bootstraps and the
  /// bonuses, each module's weighted by `weights` (lambda_k w_k, module order); adds each row's
  /// intrinsic reward sum_k lambda_k w_k b_k (in double, row order) to `intrinsic_sum`.
  void combine_rewards(std::span<const double> weights, double& intrinsic_sum);
  /// GAE of every head over envs in blocks on `exec` (each env's rows alone: the same on any
  /// threads), then the advantage the update uses.
  void compute_advantages(const PpoConfig& ppo, Executor& exec);
  /// 1 - Var(R - V_old) / Var(R) of the first head over every row (R the GAE return, V_old the
  /// value at collection); NaN when Var(R) = 0.
  double explained_variance() const;
};

/// A rollout of T steps x N envs as GAE reads it: row t * N + i; `values` [T N x heads] (the
/// critic's heads of each row, extrinsic first), `next_values` [N x heads] (V(s_T)), `done` [T N]
/// (the step ended the episode).
struct GaeRollout {
  int steps = 0, num_envs = 0, heads = 1;
  std::span<const float> values, next_values;
  std::span<const uint8_t> done;
};

/// Generalised advantage estimation of one value head for envs [env_begin, env_end):
///   delta_t = r_t + gamma V(s_{t+1}) m_t - V(s_t),  A_t = delta_t + gamma lambda m_t A_{t+1},
/// m_t = 0 where the step ended the episode and `episodic`, else 1 (a non-episodic return runs
/// on into the next episode's first state, as RND's intrinsic one). Writes adv [T N] and the
/// head's column of ret [T N x heads] (= A + V).
void gae(const GaeRollout& r, int head, std::span<const float> rew, float gamma, float lambda,
         bool episodic, int env_begin, int env_end, std::span<float> adv, std::span<float> ret);

}  // namespace ige::train
