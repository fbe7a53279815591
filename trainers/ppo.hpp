#pragma once
/// Batched PPO over any vector env: the loop.
///
/// Data flow of one update: for T steps { the env's observations -> the observation encoding
/// (running normaliser, dense rows or one-hot columns) -> one batched forward of actor and
/// critic over all envs (fixed row chunks on the executor) -> per-env sampling (each env its own
/// Pcg32 stream) -> intrinsic on_step (count, IGE-LLM look-ups) -> env.step } -> intrinsic
/// on_rollout (ICM, RND) -> r_c = r_e + sum lambda w b -> GAE (or, with two value heads, GAE of
/// r_e and of sum lambda w b apart, each with its own discount) -> the learner (PpoLearner:
/// epochs x minibatches of chunked gradients summed in chunk order -> grad-norm clip -> Adam)
/// -> intrinsic update -> evaluation and metrics through Hooks.
/// Nothing in it depends on the thread count, so 1 and N threads give the same metrics.
///
/// Files: ppo.cpp the loop, collect.cpp the collection (every env step of training),
/// rollout.hpp the buffer and GAE, encoding.hpp the network inputs, learner.hpp the update,
/// evaluate.hpp the evaluation, metrics.hpp what is measured.
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/comm.hpp"
#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "trainers/config.hpp"
#include "trainers/encoding.hpp"
#include "trainers/evaluate.hpp"
#include "trainers/intrinsic.hpp"
#include "trainers/learner.hpp"
#include "trainers/metrics.hpp"
#include "trainers/policy.hpp"
#include "trainers/rollout.hpp"

namespace ige::llm {
class RatingService;
}

namespace ige::train {

class PpoTrainer {
 public:
  /// `eval_env` may be null (no evaluation). `ratings` is the IGE-LLM service, if any: its cache
  /// and counters are part of the training state (save_state).
  PpoTrainer(VecEnv& env, VecEnv* eval_env, const TrainConfig& config, Executor& exec,
             std::vector<std::unique_ptr<IntrinsicModule>> modules,
             llm::RatingService* ratings = nullptr);
  // The encoding and the learner hold references into the trainer.
  PpoTrainer(const PpoTrainer&) = delete;
  PpoTrainer& operator=(const PpoTrainer&) = delete;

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

  const ActorCritic& model() const { return model_; }
  const TimeShares& times() const { return times_; }
  int64_t env_steps() const { return env_steps_done_; }
  const std::vector<MetricsRow>& history() const { return history_; }

 private:
  /// Episodes that ended in the rollout just collected (UpdateStats).
  struct RolloutEpisodes {
    double return_sum = 0, length_sum = 0;
    int64_t count = 0;
  };

  // collect.cpp: every env step of training.
  /// ppo.stagger_steps random steps of every env, each restarting after its own random one.
  void stagger();
  /// One rollout of rollout_steps_ steps into rollout_, at `progress` (env steps done / total)
  /// of the run.
  void collect(float progress);
  /// The bootstrap of step `step`'s envs in truncated_envs_ (a time limit, not the task, ended
  /// them): gamma V(final observation) per head.
  void bootstrap_truncated(int step);

  // ppo.cpp: the loop.
  /// The intrinsic bonuses of the whole rollout (on_rollout), the combined reward and GAE.
  void compute_advantages();
  /// UpdateStats of update `update` (0-based) just done.
  UpdateStats update_stats(int64_t update, float lr, double explained_variance,
                           double wall_s) const;
  /// Evaluates the policy now into a metrics row (with the statistics since the last one).
  MetricsRow evaluate_now(double wall_s);
  MetricsRow make_row(double wall_s);
  RolloutView rollout_view() const;
  /// Where module m's seconds count: TimeShares::llm for IGE-LLM, intrinsic for the others.
  double& seconds_of(const IntrinsicModule& m);

  VecEnv& env_;
  VecEnv* eval_env_;
  TrainConfig config_;
  Executor& exec_;
  Comm* comm_ = nullptr;  // split_updates_over
  std::vector<std::unique_ptr<IntrinsicModule>> modules_;
  llm::RatingService* rating_service_;  // its state is saved with the run's
  ActorCritic model_;
  int num_envs_, rollout_steps_, obs_dim_, num_actions_, value_heads_ = 1;
  bool modules_need_keys_ = false, modules_need_obs_ = false;
  /// The modules get the rows' one-hot columns, not the dense rows (RolloutView::hot).
  const OneHotObservations* modules_one_hot_ = nullptr;
  std::unique_ptr<ObservationEncoding> encoding_;
  std::unique_ptr<PpoLearner> learner_;
  RolloutBuffer rollout_;
  std::vector<Pcg32> action_streams_;  // env i's action sampling stream
  Pcg32 update_stream_;                // the learner's minibatch shuffles and the modules' updates
  ForwardWork forward_work_;
  std::vector<uint64_t> state_keys_;  // VecEnv::state_keys of s_t (modules_need_keys_)
  FloatVec next_logits_;              // the actor's logits of s_T, computed beside V(s_T), not read
  std::vector<double> episode_returns_;   // each env's extrinsic return since its reset
  std::vector<int64_t> episode_lengths_;  // each env's steps since its episode's reset (saved)
  RolloutEpisodes rollout_episodes_;
  // The time-limited envs of a step and their final observations' forward (bootstrap).
  std::vector<int> truncated_envs_;
  FloatVec truncated_raw_, truncated_normed_, truncated_values_, truncated_logits_;
  ForwardWork truncated_work_;
  bool want_update_stats_ = false;  // train(): the learner computes UpdateStats' sums
  // Statistics since the last evaluation (metrics.csv's train_return and intrinsic_mean).
  double train_return_sum_ = 0, intrinsic_sum_ = 0;
  int64_t train_episodes_ = 0, intrinsic_rows_ = 0;
  double intrinsic_weight_ = 1;  // w_i now (modules that decay)
  int64_t env_steps_done_ = 0;
  bool resumed_ = false;  // load_state ran: train() goes on from env_steps_done_
  TimeShares times_;
  std::vector<MetricsRow> history_;
};

}  // namespace ige::train
