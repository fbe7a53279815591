#pragma once
/// The vector environment: the only thing a trainer sees of a scene.
///
/// Data flow of one step: actions [num_envs] -> step() -> the scene's systems over all env
/// instances in parallel -> observations [num_envs x obs_dim], rewards, terminated, truncated,
/// written in place into buffers the env owns; finished envs are reset automatically in the same
/// step (their last observation is kept in final_observations()).
///
/// The core below is what every scene has and every trainer uses; what only some consumers need
/// (state keys and texts, named actions, one-hot columns, geometry, snapshots, the MPI split)
/// is a capability a scene offers and a consumer asks for (engine/capabilities.hpp).
#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/capabilities.hpp"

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

/// What a scene tells the trainer and the LLM system about its task.
struct TaskInfo {
  std::string scene;    ///< the scene's registry name (SceneInfo::name)
  std::string variant;  ///< e.g. "paper"
  std::string goal;     ///< the task, goal and constraints in plain words (for the system prompt)
  std::vector<std::string> action_names;
  int max_episode_steps = 0;  ///< the longest an episode can run (time limit or natural length)
  /// The extrinsic episode returns VecEnv::normalized_return maps to 0 (the worst) and 1 (the
  /// optimal one).
  double worst_return = 0, optimal_return = 1;
};

/// What a VecEnv is, as data (EnvPool's spec): its spaces and its task.
struct EnvSpec {
  Space observation, action;
  TaskInfo task;
};

class VecEnv {
 public:
  VecEnv() = default;
  VecEnv(const VecEnv&) = delete;  // the capabilities point into the env itself
  VecEnv& operator=(const VecEnv&) = delete;
  virtual ~VecEnv() = default;

  virtual int num_envs() const = 0;
  virtual const EnvSpec& spec() const = 0;
  const Space& observation_space() const { return spec().observation; }
  const Space& action_space() const { return spec().action; }
  const TaskInfo& task() const { return spec().task; }
  size_t obs_dim() const { return observation_space().flat_size(); }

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

  /// An episode's extrinsic return mapped to [0, 1] between the task's worst_return (0) and
  /// optimal_return (1); when optimal_return <= worst_return, 1 from optimal_return on, else 0.
  double normalized_return(double episode_return) const;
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

  /// Hash of the whole state (components and output buffers); equal across thread counts.
  virtual uint64_t state_hash() const = 0;

  /// Capability T (engine/capabilities.hpp) if this env offers it, else null.
  template <class T>
  const T* capability() const {
    return static_cast<const T*>(capabilities_[slot<T>()]);
  }
  template <class T>
  T* capability() {
    return static_cast<T*>(capabilities_[slot<T>()]);
  }

 protected:
  /// Offers capability T: call it in the constructor, as `offer<StateKeys>(this)`; null takes
  /// an offer back.
  template <class T>
  void offer(T* c) {
    capabilities_[slot<T>()] = c;
  }

 private:
  template <class T>
  static constexpr size_t slot() {
    static_assert(CapabilityInfo<T>::kIndex >= 0 && CapabilityInfo<T>::kIndex < kNumCapabilities);
    return static_cast<size_t>(CapabilityInfo<T>::kIndex);
  }
  std::array<void*, kNumCapabilities> capabilities_{};  // each slot holds its interface's T*
};

/// The UsageError require<T> throws: it names the env's scene, the capability and `what_for`.
[[noreturn]] void missing_capability(const VecEnv& env, std::string_view capability,
                                     std::string_view what_for);

/// Capability T of `env`; throws UsageError when the env has none, e.g. "--scene corridor has no
/// state texts (StateTexts), which the LLM rating service needs".
template <class T>
const T& require(const VecEnv& env, std::string_view what_for) {
  const T* c = env.capability<T>();
  if (!c) missing_capability(env, CapabilityInfo<T>::kName, what_for);
  return *c;
}
template <class T>
T& require(VecEnv& env, std::string_view what_for) {
  T* c = env.capability<T>();
  if (!c) missing_capability(env, CapabilityInfo<T>::kName, what_for);
  return *c;
}

}  // namespace ige
