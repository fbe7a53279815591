#pragma once
/// Batched PPO over any vector env.
///
/// Data flow of one update: for T steps { raw obs -> running normaliser -> one batched forward
/// of actor and critic over all envs (fixed row chunks on the executor) -> per-env sampling
/// (each env its own Pcg32 stream) -> intrinsic on_step (count, IGE-LLM look-ups) -> env.step }
/// -> intrinsic on_rollout (ICM, RND) -> r_c = r_e + sum lambda w b -> GAE (or, with two value
/// heads, GAE of r_e and of sum lambda w b apart, each with its own discount) -> epochs x
/// minibatches of chunked GEMM gradients summed in chunk order -> grad-norm clip -> Adam.
/// Nothing in it depends on the thread count, so 1 and N threads give the same metrics.
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "engine/comm.hpp"
#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "trainers/config.hpp"
#include "trainers/intrinsic.hpp"
#include "trainers/policy.hpp"

namespace ige::llm {
class RatingService;
}

namespace ige::train {

/// One sample of a PPO minibatch: the actor's logits now, the action taken, its log-probability
/// when it was taken, its (normalised) advantage, the critic's value now and then, the return.
struct PpoSample {
  const float* logits = nullptr;
  int num_actions = 0;  ///< at most 64
  int action = 0;
  float old_logp = 0, adv = 0, value = 0, old_value = 0, ret = 0;
};

/// The clipped PPO loss of one sample with its entropy bonus and (clipped) value loss:
///   max(-A r, -A clip(r, 1 - c, 1 + c)) - ent H(pi) + vf / 2 max((v - R)^2, (v_c - R)^2),
/// r = pi(a) / pi_old(a), v_c = v_old + clip(v - v_old, -c, c) (value clipping when
/// `clip_value`). Writes d(loss)/d(logits) to `dlogits` (num_actions floats) and d(loss)/d(value)
/// to `dvalue`; returns the loss. The update scales both by 1 / minibatch size.
float ppo_sample_loss(const PpoSample& s, float clip, float ent_coef, float vf_coef,
                      bool clip_value, float* dlogits, float* dvalue);

/// The (clipped) value loss vf / 2 max((v - R)^2, (v_c - R)^2) of one value head alone (the
/// second head of PpoConfig::intrinsic_head); writes d(loss)/d(v) to `dvalue`.
float ppo_value_loss(float value, float old_value, float ret, float clip, float vf_coef,
                     bool clip_value, float* dvalue);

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

/// Seconds spent in each part of training.
struct TimeShares {
  double env = 0, inference = 0, update = 0, llm = 0, intrinsic = 0, eval = 0, total = 0;
};

struct EvalResult {
  double mean_return = 0;  ///< mean normalised extrinsic return over the eval episodes
  double success = 0;      ///< share of eval episodes that reached the goal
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
  int64_t llm_queries = 0, dict_hits = 0, dict_size = 0;
};

/// Every env of `env` runs one episode from reset(seed), extrinsic reward only; `choose` fills
/// one action per env for the current state. An episode that outruns the task's longest counts
/// with the return it had (no success). Shared by the greedy and the LLM-argmax evaluations.
EvalResult evaluate_episodes(VecEnv& env, uint64_t seed,
                             const std::function<void(std::span<int32_t>)>& choose);

/// Greedy evaluation: every eval env runs one episode (argmax actions, extrinsic reward only).
EvalResult evaluate_greedy(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                           int chunk_rows);

/// Sampled evaluation: the episodes of evaluate_greedy (same seed, same starts), each env's
/// actions drawn from the softmax with its own stream (seed, env index), so the result does not
/// depend on the thread count.
EvalResult evaluate_sampled(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                            int chunk_rows);

class PpoTrainer {
 public:
  /// `eval_env` may be null (no evaluation). `ratings` is the IGE-LLM service, if any (for the
  /// llm_queries / dict columns).
  PpoTrainer(VecEnv& env, VecEnv* eval_env, const TrainConfig& config, Executor& exec,
             std::vector<std::unique_ptr<IntrinsicModule>> modules,
             llm::RatingService* ratings = nullptr);

  struct Hooks {
    std::function<void(const MetricsRow&)> on_eval;  ///< after each evaluation
    std::function<void(int64_t done, int64_t total)> on_update;
    /// After each whole update and its evaluation, if any: a point save_state can resume from.
    std::function<void(int64_t updates_done)> on_boundary;
  };
  /// Trains for config.env_steps env steps (rounded up to whole rollouts); after load_state it
  /// goes on from the update the state was saved at.
  void train(const Hooks& hooks);

  /// Whether save_state can capture this run: empty, or why not (the env's reason).
  std::string snapshot_unsupported() const { return env_.snapshot_unsupported(); }
  /// The whole training state at an update boundary (on_boundary): weights, optimiser moments,
  /// normalisers, the intrinsic modules, the rating service's cache and counters, the env, every
  /// RNG stream, the statistics and metrics so far and the seconds spent. A run restored from it
  /// computes what the saved one would have (times aside).
  void save_state(ByteWriter& w) const;
  /// Restores save_state's output into a trainer made with the same config and env; throws
  /// UsageError when it does not fit.
  void load_state(ByteReader& r);

  /// A run split over MPI ranks (env and eval env DistributedVecEnvs over `comm`, this trainer
  /// on every rank in lock-step): each update's gradient chunks are shared out over the ranks
  /// and summed in chunk order (chunked_grad), so R ranks give one process's weights.
  void split_updates_over(Comm& comm) { comm_ = &comm; }

  const ActorCritic& model() const { return ac_; }
  const TimeShares& times() const { return times_; }
  int64_t env_steps() const { return steps_done_; }
  const std::vector<MetricsRow>& history() const { return history_; }

 private:
  /// Whether module m's weight decays with w_i (IGE-LLM's, or every one with decay "all").
  bool decays(const IntrinsicModule& m) const {
    return m.decays() || cfg_.intrinsic.decay == "all";
  }
  /// ppo.stagger_steps random steps of every env, each restarting after its own random one.
  void stagger();
  void collect(float progress);
  void compute_advantages();
  void update(float lr);
  MetricsRow make_row(double wall);

  VecEnv& env_;
  VecEnv* eval_env_;
  TrainConfig cfg_;
  Executor& exec_;
  Comm* comm_ = nullptr;  // split_updates_over
  std::vector<std::unique_ptr<IntrinsicModule>> modules_;
  llm::RatingService* ratings_;
  ActorCritic ac_;
  Adam adam_actor_, adam_critic_;
  int n_, t_, d_, a_, heads_ = 1;
  bool need_keys_ = false, need_obs_ = false;
  std::vector<Pcg32> env_rng_;
  Pcg32 rng_;
  // Rollout buffers, [T x N] rows.
  // values_ and ret_ hold heads_ values a row (extrinsic first); rew_i_ and boot_i_ the
  // intrinsic head's reward and time-limit bootstrap (two heads only).
  FloatVec obs_, logits_, logp_, values_, rew_e_, boot_, rew_, adv_, ret_, rew_i_, boot_i_, adv_i_;
  std::vector<int32_t> act_;
  std::vector<uint8_t> done_;
  FloatVec raw_obs_, raw_next_;
  std::vector<FloatVec> bonus_;
  std::vector<uint64_t> keys_;
  FloatVec next_value_, next_obs_n_, step_logits_;
  std::vector<double> ep_ret_;
  ForwardWork fwork_;
  // Update scratch.
  std::vector<int> idx_;
  FloatVec grad_;
  std::vector<FloatVec> bufs_;
  struct ChunkWork {
    Mat x, dl, dv;
    std::vector<int32_t> step;  ///< each row's rollout step (its normaliser statistics)
    std::vector<int32_t> hot;   ///< one-hot rows: each row's column (step is its group)
    FloatVec value;             ///< one-hot rows: what each row's 1 normalised to
    MlpWork wa, wc;
  };
  std::vector<ChunkWork> cwork_;
  // One-hot observations kept compact (ppo.one_hot_rows, and an env whose rows are one-hot:
  // VecEnv::one_hot_observations): obs_ and next_obs_n_ stay empty, and row k of the rollout is
  // hot_base_ row k / N (what a 0 normalised to at that step) with column hot_col_[k] holding
  // hot_val_[k] (what its 1 normalised to). The gradient grad_ then ends with each network's
  // layer-0 dz summed per rollout step (Mlp::backward_one_hot).
  bool hot_ = false;
  Mat hot_base_, step_base_;
  std::vector<int32_t> hot_col_, zero_group_, next_col_;
  FloatVec hot_val_, next_val_, one_val_;
  size_t tail_a_ = 0, tail_c_ = 0;  // offsets in grad_ of the actor's and critic's dz sums
  // The columns any rollout held (sorted): elsewhere the base rows are exactly 0, and so are
  // layer 0's weight rows' gradients and Adam moments, so the base products, Adam and the
  // gradient norm leave them out (Adam and the norm: the same bits as over every row; the
  // products: the same sums less exact zeros). ranges_*_: the parameters that leaves, in the
  // actor's, the critic's and grad_'s indices (dense rows: every parameter).
  std::vector<uint8_t> seen_;
  std::vector<int32_t> active_;
  std::vector<std::pair<size_t, size_t>> ranges_a_, ranges_c_, ranges_grad_;
  void mark_active(std::span<const int32_t> cols);
  void rebuild_ranges();
  /// env_'s one-hot rows now into cols / vals (what they normalise to with the current
  /// statistics), step_base_ their base row; `update_stats` first adds them to the normaliser.
  void one_hot_rows_now(std::span<int32_t> cols, std::span<float> vals, bool update_stats);
  FloatVec trunc_obs_, trunc_vals_, trunc_logits_, trunc_raw_;
  ForwardWork trunc_work_;
  std::vector<int> trunc_idx_;
  // Statistics since the last evaluation.
  double train_ret_sum_ = 0, intrinsic_sum_ = 0, w_now_ = 1;
  int64_t train_eps_ = 0, intrinsic_rows_ = 0;
  int64_t steps_done_ = 0;
  bool resumed_ = false;  // load_state ran: train() goes on from steps_done_
  TimeShares times_;
  std::vector<MetricsRow> history_;
};

}  // namespace ige::train
