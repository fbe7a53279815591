#pragma once
/// A batch of envs split over the ranks of a Comm: each rank steps its contiguous share (a local
/// VecEnv made for it, whose instances carry their global indices for every RNG stream), and
/// after each step or reset every rank holds the whole batch's outputs (observations, final
/// observations, rewards, flags), gathered in rank order. To the trainer it is one VecEnv of the
/// global size, so a trainer run on every rank in lock-step computes what one process with the
/// same total envs computes. Every call that changes or reads remote state (reset, reset_next,
/// step, state_keys, named_actions, one_hot_columns, state_texts, state_hash) is a collective:
/// call it on every rank alike.
///
/// The local env must offer SplitBatch. Of the other capabilities it forwards those a trainer
/// asks for, each where the local env offers it: StateKeys, StateTexts, NamedActions,
/// OneHotObservations (gathered) and Snapshots (each rank its own part).
#include <memory>
#include <vector>

#include "engine/comm.hpp"
#include "engine/vecenv.hpp"

namespace ige {

class DistributedVecEnv final : public VecEnv,
                                public StateKeys,
                                public StateTexts,
                                public NamedActions,
                                public OneHotObservations,
                                public Snapshots {
 public:
  /// `local` holds envs [comm.first(rank, total), comm.first(rank + 1, total)) of `total`.
  DistributedVecEnv(std::unique_ptr<VecEnv> local, int total, Comm& comm);

  int num_envs() const override { return total_; }
  const EnvSpec& spec() const override { return local_->spec(); }

  void reset(uint64_t seed) override;
  void reset_each(std::span<const uint64_t> seeds) override;
  void reset_next(int env) override;
  void step(std::span<const int32_t> actions) override;

  std::span<const float> observations() const override { return obs_; }
  std::span<const float> final_observations() const override { return final_obs_; }
  std::span<const float> rewards() const override { return reward_; }
  std::span<const uint8_t> terminated() const override { return term_; }
  std::span<const uint8_t> truncated() const override { return trunc_; }

  /// The owner's verdict, taken right after the step on the return it summed itself from the
  /// env's rewards since its reset (the `episode_return` given here is not used).
  bool is_success(int env, double episode_return) const override;
  /// The owner's progress, taken right after the step as is_success.
  double progress(int env) const override;

  void state_keys(std::span<uint64_t> out) const override;
  void named_actions(std::span<int32_t> out) const override;
  void one_hot_columns(std::span<int32_t> out) const override;
  /// Only for this rank's envs; state_texts serves any env.
  std::string state_text(int env) const override;
  std::vector<std::string> state_texts(std::span<const int> envs) const override;

  /// A hash of every rank's local hash, in rank order (not the one-process hash).
  uint64_t state_hash() const override;
  /// This rank's part: its local env's state and its copy of the gathered outputs. Each rank
  /// saves and loads its own (the run keeps one file per rank); a load checks the rank and size.
  void save_state(ByteWriter& w) const override;
  void load_state(ByteReader& r) override;

 private:
  void gather();
  /// Bytes of one env's row in gather's blocks.
  size_t row_bytes() const { return 2 * d_ * sizeof(float) + sizeof(float) + sizeof(double) + 3; }
  bool mine(int env) const { return env >= first_ && env < first_ + local_->num_envs(); }
  /// The rank that holds global env `env`.
  int owner_of(int env) const;

  std::unique_ptr<VecEnv> local_;
  int total_, first_;
  Comm& comm_;
  size_t d_;
  std::vector<size_t> count_;  // per rank: its envs
  std::vector<float> obs_, final_obs_, reward_;
  std::vector<uint8_t> term_, trunc_, success_;
  std::vector<char> send_, recv_;  // gather's blocks
  std::vector<double> ret_;        // this rank's envs' returns since their reset (for is_success)
  std::vector<uint8_t> local_success_;
  std::vector<double> local_progress_, progress_;  // NaN: not measured (or no episode ended)
  mutable std::vector<uint64_t> local_keys_;
  mutable std::vector<int32_t> local_named_, local_hot_;
  mutable std::vector<size_t> named_count_;  // per rank: its envs x action names
};

}  // namespace ige
