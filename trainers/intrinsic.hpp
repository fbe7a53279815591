#pragma once
/// Intrinsic rewards behind one interface. A module gives a bonus per transition, either while
/// the rollout runs (on_step: the env is still in s_t, so state keys and phi(s) are at hand:
/// count, IGE-LLM) or over the whole rollout at its end (on_rollout: batched networks: ICM,
/// RND), and may learn from the rollout (update). The trainer adds
/// r_c = r_e + sum_k lambda_k * w_k * b_k, with w_k decaying linearly from 1 to 0 where the
/// module decays() (IGE-LLM's, the paper's w_i; every module's with IntrinsicConfig::decay
/// "all") and w_k = 1 for the others. What a module is (kind()) decides where its seconds count
/// (TimeShares::llm for IGE-LLM, else intrinsic).
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "trainers/config.hpp"
#include "trainers/metrics.hpp"
#include "trainers/mlp.hpp"

namespace ige::llm {
class RatingService;
}

namespace ige::train {

/// The env during step t of a rollout, before the actions are applied.
struct StepView {
  const VecEnv& env;
  int t = 0;
  std::span<const uint64_t> keys;    ///< the env's StateKeys of s_t (when a module needs keys)
  std::span<const int32_t> actions;  ///< a_t
};

/// A finished rollout, [steps x envs] rows in time-major order.
struct RolloutView {
  int steps = 0, envs = 0, obs_dim = 0, num_actions = 0;
  std::span<const float> obs;       ///< raw s_t [rows x obs_dim] (when a module needs obs)
  std::span<const float> next_obs;  ///< raw s_{t+1}, the final observation where an episode ended
  std::span<const int32_t> actions;
  std::span<const uint8_t> dones;  ///< an episode ended at this step
  /// One-hot rows kept as columns (IntrinsicModule::reads_one_hot): when these are given, obs and
  /// next_obs are empty and row k of s_t (s_{t+1}) is all 0 but a 1 in column hot[k]
  /// (next_hot[k]), or all 0 where the column is -1.
  std::span<const int32_t> hot, next_hot;
  int rows() const { return steps * envs; }
  bool one_hot() const { return !hot.empty(); }
};

/// What an intrinsic module is.
enum class IntrinsicKind {
  kIgeLlm,  ///< IGE-LLM: the rating service's D(s, a)
  kCount,   ///< visit counts
  kIcm,     ///< ICM's forward-model error
  kRnd,     ///< RND's prediction error
};
/// The method-name part of a kind ("ige", "count", "icm", "rnd"), as a saved state names it.
const char* intrinsic_name(IntrinsicKind kind);

class IntrinsicModule {
 public:
  /// w decays by default for IGE-LLM only (set_decays overrides it).
  IntrinsicModule(IntrinsicKind kind, double lambda)
      : kind_(kind), lambda_(lambda), decays_(kind == IntrinsicKind::kIgeLlm) {}
  virtual ~IntrinsicModule() = default;
  IntrinsicKind kind() const { return kind_; }
  std::string name() const { return intrinsic_name(kind_); }
  virtual bool needs_keys() const { return false; }
  virtual bool needs_obs() const { return false; }
  /// Whether the module computes from RolloutView::hot / next_hot, the one-hot rows' columns, when
  /// the trainer gives them instead of the dense rows (the env's rows are one-hot,
  /// OneHotObservations, and ppo.one_hot_rows): what the dense rows would give, in O(rows) instead
  /// of O(rows x obs_dim) (count: the same keys and counts; RND and ICM: up to the order of
  /// float sums).
  virtual bool reads_one_hot() const { return false; }
  /// Whether the weight w decays over training.
  bool decays() const { return decays_; }
  void set_decays(bool decays) { decays_ = decays; }
  /// Bonus of step t, one per env (out has num_envs values).
  virtual void on_step(const StepView& view, Executor& exec, std::span<float> out) {}
  /// Bonus of every transition of the rollout (out has rows() values), after it ends.
  virtual void on_rollout(const RolloutView& r, Executor& exec, std::span<float> out) {}
  /// Learns from the rollout.
  virtual void update(const RolloutView& r, Executor& exec, Pcg32& rng, float progress) {}
  /// What the module has learnt or counted so far (resumable training); default: nothing.
  virtual void save_state(ByteWriter&) const {}
  virtual void load_state(ByteReader&) {}
  /// Fills the metrics row's columns that describe this module (IGE-LLM: the rating service's
  /// queries, dictionary hits and size); default: none.
  virtual void report(MetricsRow&) const {}
  double lambda() const { return lambda_; }

 private:
  IntrinsicKind kind_;
  double lambda_;
  bool decays_;
};

/// 1 / sqrt(N(s')) with N counted over the visited states s' = s_{t+1}, the final state of an
/// episode included (Bellemare et al. 2016; Tang et al. 2017), identified by their observation:
/// exactly, or by its SimHash code for continuous observations (IntrinsicConfig::count_hash).
/// Counts rise row by row in time-major, env order, so the result does not depend on threads.
std::unique_ptr<IntrinsicModule> make_count(double lambda, const IntrinsicConfig& c, int obs_dim,
                                            uint64_t seed);
/// ICM (Pathak et al. 2017): features phi, inverse model (phi(s), phi(s')) -> a, forward model
/// (phi(s), a) -> phi(s'); loss (1 - beta) L_inverse + beta L_forward; bonus = 0.5 |error|^2.
std::unique_ptr<IntrinsicModule> make_icm(double lambda, const IntrinsicConfig& c, int obs_dim,
                                          int num_actions, int chunk_rows, uint64_t seed);
/// RND (Burda et al. 2018): a fixed random target and a trained predictor on normalised
/// observations; bonus = prediction error / running std of the discounted intrinsic return,
/// which is never cut at episode ends. The predictor trains on a random share of each rollout
/// (c.rnd_update_proportion); the first c.rnd_warmup_rollouts rollouts only fit the observation
/// normaliser (bonus 0, no training).
std::unique_ptr<IntrinsicModule> make_rnd(double lambda, const IntrinsicConfig& c, int obs_dim,
                                          int num_envs, double gamma, int chunk_rows,
                                          uint64_t seed);
/// IGE-LLM: r_i = D(s_t, a_t) from the rating service (a miss gives 0 and is counted there).
std::unique_ptr<IntrinsicModule> make_ige(double lambda, llm::RatingService& ratings, int num_envs);

/// The modules of a method ("rl" gives none); under IntrinsicConfig::decay "all" every one decays.
std::vector<std::unique_ptr<IntrinsicModule>> make_modules(const TrainConfig& c, int obs_dim,
                                                           int num_actions,
                                                           llm::RatingService* ratings);

}  // namespace ige::train
