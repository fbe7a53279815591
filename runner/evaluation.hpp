#pragma once
/// The evaluation loop that `ige eval` and `ige robustness` share: a policy (the scene's oracle,
/// uniform random, or a trained checkpoint, greedy or sampled) over a number of episodes, and the
/// trained run as evaluation sees it (its checkpoint and the setup its config.json records).
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/rng.hpp"
#include "engine/vecenv.hpp"
#include "scenes/scene_args.hpp"
#include "trainers/checkpoint.hpp"

namespace ige::run {

/// An `ige train --out DIR` run: its checkpoint and what DIR/config.json says of its setup.
struct TrainedRun {
  std::string dir;
  std::string scene;           ///< the scene it was trained on (the checkpoint's)
  std::string variant;         ///< e.g. "paper", "case7"
  SceneArgs scene_args;        ///< the scene flags it was trained with (empty without config.json)
  std::string method;          ///< e.g. "rl", "ige"
  std::string seed;            ///< the training seed as text ("" without config.json)
  std::string scene_revision;  ///< config.json's `scene_revision` ("" when not recorded)
  std::string rater = "?";     ///< run::rater_label of its training config ("?" without one)
  int64_t env_steps = 0;       ///< env steps behind the checkpoint
  std::string model_id;        ///< hash of policy.json: equal ids, equal models
  std::shared_ptr<train::CheckpointPolicy> policy;
};

/// Loads DIR/checkpoint/policy.json and DIR/config.json (when there). Throws UsageError naming
/// --checkpoint (or `flag`) when there is no checkpoint or a file is damaged.
TrainedRun load_run(const std::string& dir, const std::string& flag = "--checkpoint");

/// The scene flags to evaluate `run` with: the run's own (with the defaults of its scene revision
/// written out, SceneInfo::args_of_revision), overridden by `given`. `scene` is the scene asked
/// for ("" when not asked); another scene than the run's throws UsageError naming it.
SceneArgs run_scene_args(const TrainedRun& run, const std::string& scene, const SceneArgs& given);

/// The stream a sampled checkpoint policy draws its actions from in evaluation episode `episode`
/// of an evaluation seeded `seed` (`ige eval`, `ige robustness`; `ige rollout` plays episode 0).
inline Pcg32 eval_policy_stream(uint64_t seed, uint64_t episode) {
  return Pcg32::from(seed ^ 0x9E3779B97F4A7C15ull, episode);
}

/// `--epsilon`: throws UsageError unless it is in [0, 1], and unless it is 0 without the oracle.
void check_epsilon(double epsilon, bool oracle);

/// The scene's oracle for `env` (its SceneInfo's); throws UsageError naming --policy when the
/// scene has none.
const std::function<int32_t(const VecEnv&, int)>& scene_oracle(const VecEnv& env);

/// The oracle's action for env `i`, or with probability `epsilon` a uniformly random one, drawn
/// from `rng` (`ige eval` and `ige rollout --epsilon`).
int32_t oracle_choice(const std::function<int32_t(const VecEnv&, int)>& oracle, const VecEnv& env,
                      int i, double epsilon, Pcg32& rng);

/// What to evaluate. policy: "oracle" (a scene with one), "random" or "checkpoint"
/// (`checkpoint` set).
struct EvalSpec {
  std::string policy = "oracle";
  train::CheckpointPolicy* checkpoint = nullptr;
  bool greedy = false;  ///< checkpoint: argmax instead of sampling
  /// oracle: the share of decisions that take a uniformly random action instead (a learning
  /// policy's stray choices: how well the skills recover from one another's interruptions).
  double epsilon = 0;
  int episodes = 20;
  uint64_t seed = 0;
  /// Called after every finished episode with the episodes finished so far and `episodes`.
  std::function<void(int done, int total)> progress;
};

struct EvalStats {
  int episodes = 0, successes = 0;
  double return_sum = 0, decision_sum = 0;
  /// Sum of the episodes' partial progress (VecEnv::progress); NaN when the scene has none.
  double progress_sum = 0;
  std::map<std::string, int> failed_at;  ///< ROMAN: failed episodes by the sub-task not done
  double success_rate() const { return episodes ? static_cast<double>(successes) / episodes : 0; }
  double progress_mean() const { return episodes ? progress_sum / episodes : 0; }
};

/// The env count for `episodes` episodes: `envs` (at most `episodes`), or 0 for one env per
/// episode up to 64. Throws UsageError on a negative count.
int eval_env_count(int envs, int episodes);

/// Runs `spec` on `env`: every env plays episodes back to back until `spec.episodes` have
/// started and finished (episode k is the k-th to start; its policy draws from its own stream),
/// so the result depends on spec.seed and env.num_envs() but not on the thread count, and no env
/// waits for the slowest of a round. A checkpoint is checked against the env first (UsageError
/// naming the mismatch; another variant or ROMAN case is fine).
EvalStats run_episodes(VecEnv& env, const EvalSpec& spec);
/// The revision of run_episodes' loop: raise it when a change gives other numbers for the same
/// spec (2: envs play episodes back to back; 1: rounds). Stored results key on it.
inline constexpr int kEvalLoopRevision = 2;

/// The checkpoint records the scene and variant but not the scene's other settings (DeepSea's
/// paper observation is normalised, so a size-8 policy would load on size 16); the run folder's
/// config.json holds the task as the trainer saw it. Throws UsageError naming --checkpoint when
/// its goal text or episode length differ from `env`'s (another scene setup).
void check_run_task(const std::string& checkpoint, const VecEnv& env);

/// The action a policy ("random", "oracle" or "checkpoint") takes in env 0 of `env`, one step at
/// a time (`ige render`): the checkpoint greedy, random draws from its own stream of `seed`. The
/// oracle with `epsilon` > 0 takes a share epsilon of uniformly random actions, drawn as `ige
/// rollout --policy oracle --epsilon` draws them (oracle_choice on eval_policy_stream(seed, 0)),
/// so the first episode from a reset with `seed` is rollout's, decision for decision.
class EnvZeroPolicy {
 public:
  EnvZeroPolicy(const std::string& name, const VecEnv& env, uint64_t seed,
                const std::string& checkpoint, double epsilon = 0);
  int32_t act();

 private:
  std::string name_;
  const VecEnv& env_;
  Pcg32 rng_;
  double epsilon_;
  Pcg32 oracle_rng_;
  std::function<int32_t(const VecEnv&, int)> oracle_;
  std::unique_ptr<train::CheckpointPolicy> trained_;
};

}  // namespace ige::run
