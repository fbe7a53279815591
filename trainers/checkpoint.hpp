#pragma once
/// Checkpoints: the actor-critic and its observation normaliser as one JSON file,
/// DIR/checkpoint/policy.json, written crash-safe (to a temporary file, flushed, then renamed
/// over the old one, so a reader always sees a whole checkpoint).
///
/// For other commands (`ige render --policy checkpoint --checkpoint DIR`): GreedyPolicy loads a
/// checkpoint, checks it against an env's spaces and acts greedily on a batch of observations.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "engine/vecenv.hpp"
#include "trainers/policy.hpp"

namespace ige::train {

struct CheckpointInfo {
  std::string scene, variant;
  std::vector<std::string> action_names;
  int64_t env_steps = 0;
  std::string method;
};

/// Writes DIR/checkpoint/policy.json atomically. Throws RuntimeFailure on I/O errors.
void save_checkpoint(const std::string& dir, const ActorCritic& ac, const CheckpointInfo& info);
/// Reads a checkpoint from DIR (a run folder, its checkpoint/ folder or the policy.json file).
/// Throws UsageError naming the path when it is missing or not a checkpoint.
ActorCritic load_checkpoint(const std::string& dir, CheckpointInfo* info = nullptr);

/// A trained policy that acts greedily (argmax of the actor's logits).
class GreedyPolicy {
 public:
  /// Loads from a run folder (or its checkpoint/ folder, or the policy.json file).
  static GreedyPolicy load(const std::string& dir);
  /// Throws UsageError when the env's observation size, action count or scene differ.
  void check_env(const VecEnv& env) const;
  /// actions for `rows` raw observations [rows x obs_dim] (row-major, as VecEnv gives them).
  /// Single-threaded; keeps its scratch between calls.
  void act(std::span<const float> observations, int rows, std::span<int32_t> actions);
  int obs_dim() const { return ac_.obs_dim; }
  int num_actions() const { return ac_.num_actions; }
  const CheckpointInfo& info() const { return info_; }

 private:
  ActorCritic ac_;
  CheckpointInfo info_;
  FloatVec norm_, logits_;
  MlpWork work_;
};

}  // namespace ige::train
