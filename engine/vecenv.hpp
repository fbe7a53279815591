#pragma once
/// The vector environment: the only thing a trainer sees of a scene.
///
/// Data flow of one step: actions [num_envs] -> step() -> the scene's systems over all env
/// instances in parallel -> observations [num_envs x obs_dim], rewards, terminated, truncated,
/// written in place into buffers the env owns; finished envs are reset automatically in the same
/// step (their last observation is kept in final_observations()).
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "engine/geometry.hpp"
#include "engine/snapshot.hpp"

namespace ige {

/// An observation or action space, as data.
struct Space {
  enum class Kind { kDiscrete, kBox };
  Kind kind = Kind::kBox;
  std::vector<int> shape;           ///< Box: element shape, e.g. {4} or {N, N}
  int n = 0;                        ///< Discrete: number of actions
  std::vector<float> low, high;     ///< Box: bounds per element (flattened)
  std::vector<std::string> labels;  ///< Discrete: action names; Box: element names (may be empty)

  size_t flat_size() const {
    if (kind == Kind::kDiscrete) return 1;
    size_t s = 1;
    for (int d : shape) s *= static_cast<size_t>(d);
    return s;
  }
  static Space discrete(int n, std::vector<std::string> names) {
    Space s;
    s.kind = Kind::kDiscrete;
    s.n = n;
    s.labels = std::move(names);
    return s;
  }
  static Space box(std::vector<int> shape, float low, float high,
                   std::vector<std::string> names = {}) {
    Space s;
    s.kind = Kind::kBox;
    s.shape = std::move(shape);
    s.low.assign(s.flat_size(), low);
    s.high.assign(s.flat_size(), high);
    s.labels = std::move(names);
    return s;
  }
};

/// The offline rater's answer for one state (systems/llm's rules backend): a rating in [0, 1] per
/// action, in the order asked, a sentence of reasoning (for chain-of-thought replies), or an
/// error saying why the state cannot be rated.
struct RuleAnswer {
  std::vector<float> ratings;
  std::string reasoning;
  std::string error;
  /// Actions (indices into the ones asked) a language model could plausibly rate best here by
  /// mistake: the llm-like error model picks among them.
  std::vector<int> plausible_wrong;
  /// For the systematic error model (systems/llm RuleErrors), from the scene's own features:
  /// `key`, the state's task features as text (the same for every state of one dictionary key,
  /// so the model's draws are fixed per (seed, key)); `position`, the state's place in [0, 1)
  /// along the scene's feature order, states that share a feature side by side (DeepSea: its rank
  /// among the reachable cells, row by row; ROMAN: the case's next sub-task), -1 for none; and
  /// `misread`, the action (index into the ones asked) the scene's misconception rates best in
  /// this state (DeepSea: the other move; ROMAN: the skill of the sub-task after the next, as if
  /// the next were done), -1 for none (the state is never misrated).
  std::string key;
  double position = -1;
  int misread = -1;
  /// The state feature `ige llm agreement` groups its states by (DeepSea: "row", ROMAN:
  /// "subtasks_done", the case's own) and its value here.
  std::string feature_name;
  int feature_value = 0;
};
/// A task's own knowledge of good play, as the rules backend asks for it: the state as phi(s)
/// text (the scene's state_text) and the action names to rate.
using TaskRules =
    std::function<RuleAnswer(const std::string& state_text, const std::vector<std::string>&)>;

/// What a scene tells the trainer and the LLM system about its task.
struct TaskInfo {
  std::string scene;    ///< the scene's registry name (SceneInfo::name)
  std::string variant;  ///< e.g. "paper"
  std::string goal;     ///< the task, goal and constraints in plain words (for the system prompt)
  std::vector<std::string> action_names;
  int max_episode_steps = 0;  ///< the longest an episode can run (time limit or natural length)
  /// The task's offline rater (`--llm rules`), or empty when the scene has none.
  TaskRules rules;
  /// Whether action_names[j] is action index j in every state (true), or the index that makes
  /// that move depends on the state (bsuite DeepSea's per-cell mapping): then a rating of
  /// action_names[j] belongs to VecEnv::named_actions' index, not to index j.
  bool names_are_indices = true;
};

class VecEnv {
 public:
  virtual ~VecEnv() = default;

  virtual int num_envs() const = 0;
  virtual const Space& observation_space() const = 0;
  virtual const Space& action_space() const = 0;
  virtual const TaskInfo& task() const = 0;

  /// Starts every env instance; env i draws from the stream (seed, i).
  virtual void reset(uint64_t seed) = 0;
  /// Starts env instance i from the stream (seeds[i], 0), as a one-env instance reset(seeds[i])
  /// starts (so env i is what a vector of single envs seeded seed + i gives, Gymnasium's rule).
  virtual void reset_each(std::span<const uint64_t> seeds) = 0;
  /// Starts env `env`'s next episode from its own stream, as the automatic reset after an
  /// episode's end does (a single env's seedless reset).
  virtual void reset_next(int env) = 0;
  /// One step of every env instance. Discrete spaces: one action index per env.
  virtual void step(std::span<const int32_t> actions) = 0;
  /// Empty when every action is in the action space, else a message naming the first bad one.
  std::string check_actions(std::span<const int32_t> actions) const;

  virtual std::span<const float> observations() const = 0;        ///< [num_envs x obs_dim]
  virtual std::span<const float> final_observations() const = 0;  ///< rows valid where done
  virtual std::span<const float> rewards() const = 0;             ///< [num_envs]
  virtual std::span<const uint8_t> terminated() const = 0;        ///< [num_envs], 0 or 1
  virtual std::span<const uint8_t> truncated() const = 0;         ///< [num_envs], 0 or 1

  /// An episode's extrinsic return mapped to [0, 1]: 1 = optimal, 0 = worst.
  virtual double normalized_return(double episode_return) const = 0;
  /// Whether env `env`'s episode, which ended in the last step with this extrinsic return,
  /// reached the task's goal. Call it right after that step (before the next one): a scene may
  /// judge by the state the episode ended in rather than by the return.
  virtual bool is_success(int env, double episode_return) const = 0;
  /// Partial progress of env `env`'s episode that ended in the last step: the share in [0, 1] of
  /// the task's sub-goals it reached (1 when every one was; DeepSea: rows kept on the optimal
  /// path / N; ROMAN: the case's sub-tasks done). Call it as is_success, right after that step;
  /// for an env whose episode has not ended, that of the episode so far. NaN (the default) for a
  /// scene that does not measure it.
  virtual double progress(int env) const {
    (void)env;
    return std::numeric_limits<double>::quiet_NaN();
  }

  /// A key per env of its current state (the state the next action is taken in), for counts and
  /// the LLM dictionary. Equal keys mean equal task states.
  virtual void state_keys(std::span<uint64_t> out) const = 0;
  /// [num_envs x action_names.size()]: the action index that makes the move action_names[j] in
  /// env i's current state (identity unless task().names_are_indices is false).
  virtual void named_actions(std::span<int32_t> out) const;
  /// Whether every observation row is one-hot (all zeros but at most one 1, as bsuite DeepSea's
  /// grid); if so, `out` [num_envs] gets the column of each env's 1 in observations() (-1: an
  /// all-zero row), so a learner can keep a column instead of obs_dim() floats. False (and `out`
  /// untouched) for any other env. A distributed env gathers the columns: every rank calls it.
  virtual bool one_hot_observations(std::span<int32_t> out) const {
    (void)out;
    return false;
  }
  /// phi(s): env `env`'s current state as text for the LLM.
  virtual std::string state_text(int env) const = 0;
  /// state_text of each of `envs`, in that order (a distributed env gathers them from the ranks
  /// that hold them: every rank calls it with the same list).
  virtual std::vector<std::string> state_texts(std::span<const int> envs) const;

  /// This env's instances are envs [first, first + num_envs()) of a larger batch split over
  /// processes (engine/distributed_env.hpp): reset(seed) gives instance i the stream of global
  /// env first + i, and whatever else a scene seeds by env index uses the global index too.
  /// Throws UsageError for an env that cannot be part of a split batch.
  virtual void set_first_env(int first);

  /// Hash of the whole state (components and output buffers); equal across thread counts.
  virtual uint64_t state_hash() const = 0;
  virtual double bytes_per_env() const = 0;

  /// Snapshots for resumable training: empty when save_state / load_state capture this env's
  /// whole state (so a restored env steps on exactly as the saved one would have), else why not.
  virtual std::string snapshot_unsupported() const { return "this env cannot save its state"; }
  /// Appends the whole state; throws UsageError (snapshot_unsupported()'s reason) when it cannot.
  virtual void save_state(ByteWriter& w) const;
  /// Restores a state save_state wrote for an env of the same scene, config and size.
  virtual void load_state(ByteReader& r);

  /// The scene's shapes for vision and rendering, or null for a scene without them.
  virtual const SceneGeometry* geometry() const { return nullptr; }

  size_t obs_dim() const { return observation_space().flat_size(); }
};

}  // namespace ige
