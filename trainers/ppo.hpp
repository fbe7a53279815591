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
#include <limits>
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

/// The parts of one sample's PPO loss that the update's diagnostics (UpdateStats) sum: read off
/// the loss's own computation, so asking for them changes none of its results.
struct PpoSampleTerms {
  float policy_loss = 0;  ///< max(-A r, -A clip(r, 1 - c, 1 + c))
  float entropy = 0;      ///< H(pi)
  float log_ratio = 0;    ///< log pi(a) - log pi_old(a)
  float ratio = 0;        ///< r = exp(log_ratio)
  float value_sq = 0;     ///< max((v - R)^2, (v_c - R)^2), or (v - R)^2 without value clipping
};

/// The clipped PPO loss of one sample with its entropy bonus and (clipped) value loss:
///   max(-A r, -A clip(r, 1 - c, 1 + c)) - ent H(pi) + vf / 2 max((v - R)^2, (v_c - R)^2),
/// r = pi(a) / pi_old(a), v_c = v_old + clip(v - v_old, -c, c) (value clipping when
/// `clip_value`). Writes d(loss)/d(logits) to `dlogits` (num_actions floats) and d(loss)/d(value)
/// to `dvalue`; returns the loss. The update scales both by 1 / minibatch size. `terms`, if not
/// null, gets the loss's parts.
float ppo_sample_loss(const PpoSample& s, float clip, float ent_coef, float vf_coef,
                      bool clip_value, float* dlogits, float* dvalue,
                      PpoSampleTerms* terms = nullptr);

/// The (clipped) value loss vf / 2 max((v - R)^2, (v_c - R)^2) of one value head alone (the
/// second head of PpoConfig::intrinsic_head); writes d(loss)/d(v) to `dvalue`, and to `value_sq`,
/// if not null, max((v - R)^2, (v_c - R)^2) (PpoSampleTerms::value_sq).
float ppo_value_loss(float value, float old_value, float ret, float clip, float vf_coef,
                     bool clip_value, float* dvalue, float* value_sq = nullptr);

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
    /// After each update, right after on_update (before its evaluation, if any).
    std::function<void(const UpdateStats&)> on_update_stats;
  };
  /// Trains for config.env_steps env steps (rounded up to whole rollouts); after load_state it
  /// goes on from the update the state was saved at.
  void train(const Hooks& hooks);

  /// Whether save_state can capture this run: empty, or why not (the env offers no Snapshots).
  std::string snapshot_unsupported() const {
    return env_.capability<Snapshots>() ? "" : "--scene " + env_.task().scene + " has no snapshots";
  }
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
  /// UpdateStats::explained_variance of the rollout now in values_ and ret_.
  double explained_variance() const;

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
  std::vector<int64_t> ep_len_;  // each env's steps since its episode's reset (saved)
  ForwardWork fwork_;
  // Update scratch.
  std::vector<int> idx_;
  FloatVec grad_;
  std::vector<FloatVec> bufs_;
  // UpdateStats' sums over a chunk's samples (and over the update, in chunk order).
  struct LossSums {
    double samples = 0, policy = 0, value_sq = 0, value_sq_i = 0, entropy = 0, kl = 0, clipped = 0;
    void add(const LossSums& o) {
      samples += o.samples, policy += o.policy, value_sq += o.value_sq, value_sq_i += o.value_sq_i;
      entropy += o.entropy, kl += o.kl, clipped += o.clipped;
    }
  };
  bool stats_on_ = false;                   // train(): the update computes UpdateStats' sums
  std::vector<LossSums> stat_chunks_;       // this rank's chunks' sums, minibatch by minibatch
  std::vector<int> stat_mb_chunks_;         // each minibatch's chunk count (over every rank)
  LossSums loss_sums_;                      // the last update's total
  double ep_ret_sum_ = 0, ep_len_sum_ = 0;  // episodes ended in this rollout (UpdateStats)
  int64_t ep_count_ = 0;
  struct ChunkWork {
    Mat x, dl, dv;
    std::vector<int32_t> step;  ///< each row's rollout step (its normaliser statistics)
    std::vector<int32_t> hot;   ///< one-hot rows: each row's column (step is its group)
    FloatVec value;             ///< one-hot rows: what each row's 1 normalised to
    MlpWork wa, wc;
    LossSums sums;  ///< this chunk's samples (stats_on_)
  };
  std::vector<ChunkWork> cwork_;
  // One-hot observations kept compact (ppo.one_hot_rows, and an env whose rows are one-hot:
  // OneHotObservations): obs_ and next_obs_n_ stay empty, and row k of the rollout is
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
