#pragma once
/// Checkpoints: the actor-critic and its observation normaliser as one JSON file,
/// DIR/checkpoint/policy.json, written crash-safe (to a temporary file, flushed, then renamed
/// over the old one, so a reader always sees a whole checkpoint).
///
/// For other commands (`ige eval` and `ige render --policy checkpoint --checkpoint DIR`,
/// `ige robustness`): CheckpointPolicy loads a checkpoint, checks it against an env's spaces and
/// acts on a batch of observations, greedily or by sampling from its softmax.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "engine/rng.hpp"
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
/// The policy.json file of DIR (a run folder, its checkpoint/ folder or the file itself). Throws
/// UsageError naming the path when there is none.
std::string checkpoint_path(const std::string& dir);
/// Reads a checkpoint from DIR (a run folder, its checkpoint/ folder or the policy.json file).
/// Throws UsageError naming the path when it is missing or not a checkpoint.
ActorCritic load_checkpoint(const std::string& dir, CheckpointInfo* info = nullptr);
/// The same from the text of a policy.json (`path` names it in errors).
ActorCritic parse_checkpoint(const std::string& text, const std::string& path,
                             CheckpointInfo* info = nullptr);

/// A trained policy: the actor of a checkpoint over its observation normaliser.
class CheckpointPolicy {
 public:
  /// Loads from a run folder (or its checkpoint/ folder, or the policy.json file).
  static CheckpointPolicy load(const std::string& dir);
  /// Throws UsageError when the env's scene, observation size or action count differ from the
  /// checkpoint's; also its variant (DeepSea's variant, ROMAN's case) unless `any_variant`.
  void check_env(const VecEnv& env, bool any_variant = false) const;
  /// Greedy actions (argmax of the logits, first maximum on ties) for `rows` raw observations
  /// [rows x obs_dim] (row-major, as VecEnv gives them). Single-threaded, so the same on any
  /// thread count; keeps its scratch between calls.
  void act(std::span<const float> observations, int rows, std::span<int32_t> actions);
  /// Actions sampled from softmax(logits), row i drawing one uniform from `rngs[i]`.
  void sample(std::span<const float> observations, int rows, std::span<Pcg32> rngs,
              std::span<int32_t> actions);
  /// softmax(logits) for `rows` raw observations: `out` holds rows x num_actions values.
  void probabilities(std::span<const float> observations, int rows, std::span<float> out);
  int obs_dim() const { return ac_.obs_dim; }
  int num_actions() const { return ac_.num_actions; }
  const CheckpointInfo& info() const { return info_; }

 private:
  void logits(std::span<const float> observations, int rows);
  ActorCritic ac_;
  CheckpointInfo info_;
  FloatVec norm_, logits_;
  MlpWork work_;
};

}  // namespace ige::train
