#pragma once
/// The optional interfaces of a VecEnv, beside its core (engine/vecenv.hpp): each is what one
/// kind of consumer needs, and a scene offers only those it has. A consumer asks
/// `env.capability<T>()` (null when the env has none) or `require<T>(env, "what for")` (a
/// UsageError naming the scene, the capability and what needs it). This is the one list:
///
/// | capability           | what it gives                                   | who asks        |
/// |----------------------|-------------------------------------------------|-----------------|
/// | StateKeys            | a key per env of its task state                 | counts, the LLM
/// dictionary, prefill | | StateTexts           | phi(s), a state as text                         |
/// the LLM rating service, prefill | | NamedActions         | the index that makes each named move,
/// per state | the LLM bonus, the LLM policy, film | | OneHotObservations   | each one-hot
/// observation row as one column      | PPO's one-hot path | | SceneGeometry        | the scene's
/// shapes (engine/geometry.hpp)        | render, vision, film | | Snapshots            | save /
/// load of the whole state                  | resume files    | | SplitBatch           | instances
/// that carry global env indices         | the MPI split (DistributedVecEnv) |
///
/// A scene implements an interface and offers it in its constructor (VecEnv::offer); a wrapper
/// (DistributedVecEnv) offers what it forwards. The interfaces are never owned through these
/// pointers (protected destructors).
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/geometry.hpp"
#include "engine/snapshot.hpp"

namespace ige {

/// A key per env of its current state (the state the next action is taken in), for counts and
/// the LLM dictionary. Equal keys mean equal task states. A distributed env gathers the keys:
/// every rank calls it.
class StateKeys {
 public:
  /// `out` [num_envs].
  virtual void state_keys(std::span<uint64_t> out) const = 0;

 protected:
  ~StateKeys() = default;
};

/// phi(s): an env's current state as text for the LLM.
class StateTexts {
 public:
  /// Of env `env` (a distributed env: one this rank holds).
  virtual std::string state_text(int env) const = 0;
  /// state_text of each of `envs`, in that order (a distributed env gathers them from the ranks
  /// that hold them: every rank calls it with the same list).
  virtual std::vector<std::string> state_texts(std::span<const int> envs) const {
    std::vector<std::string> out;
    out.reserve(envs.size());
    for (int i : envs) out.push_back(state_text(i));
    return out;
  }

 protected:
  ~StateTexts() = default;
};

/// For a scene whose action names mean different indices in different states (bsuite DeepSea's
/// per-cell mapping). Without it, action_names[j] is action index j in every state.
class NamedActions {
 public:
  /// [num_envs x action_names.size()]: the action index that makes the move action_names[j] in
  /// env i's current state. A distributed env gathers them: every rank calls it.
  virtual void named_actions(std::span<int32_t> out) const = 0;

 protected:
  ~NamedActions() = default;
};

/// For a scene whose every observation row is one-hot (all zeros but at most one 1, as bsuite
/// DeepSea's grid), so a learner can keep a column instead of obs_dim() floats.
class OneHotObservations {
 public:
  /// `out` [num_envs]: the column of each env's 1 in observations() (-1: an all-zero row). A
  /// distributed env gathers the columns: every rank calls it.
  virtual void one_hot_columns(std::span<int32_t> out) const = 0;

 protected:
  ~OneHotObservations() = default;
};

/// Snapshots for resumable training: save_state / load_state capture the env's whole state, so
/// a restored env steps on exactly as the saved one would have.
class Snapshots {
 public:
  /// Appends the whole state.
  virtual void save_state(ByteWriter& w) const = 0;
  /// Restores a state save_state wrote for an env of the same scene, config and size.
  virtual void load_state(ByteReader& r) = 0;

 protected:
  ~Snapshots() = default;
};

/// For an env that can be part of a batch split over processes (engine/distributed_env.hpp).
class SplitBatch {
 public:
  /// This env's instances are envs [first, first + num_envs()) of the larger batch: reset(seed)
  /// gives instance i the stream of global env first + i, and whatever else a scene seeds by env
  /// index uses the global index too.
  virtual void set_first_env(int first) = 0;

 protected:
  ~SplitBatch() = default;
};

/// Each capability's slot and name (in require's messages). One specialisation per interface.
template <class T>
struct CapabilityInfo;
template <>
struct CapabilityInfo<StateKeys> {
  static constexpr int kIndex = 0;
  static constexpr std::string_view kName = "state keys (StateKeys)";
};
template <>
struct CapabilityInfo<StateTexts> {
  static constexpr int kIndex = 1;
  static constexpr std::string_view kName = "state texts (StateTexts)";
};
template <>
struct CapabilityInfo<NamedActions> {
  static constexpr int kIndex = 2;
  static constexpr std::string_view kName = "named actions (NamedActions)";
};
template <>
struct CapabilityInfo<OneHotObservations> {
  static constexpr int kIndex = 3;
  static constexpr std::string_view kName = "one-hot observations (OneHotObservations)";
};
template <>
struct CapabilityInfo<SceneGeometry> {
  static constexpr int kIndex = 4;
  static constexpr std::string_view kName = "scene geometry (SceneGeometry)";
};
template <>
struct CapabilityInfo<Snapshots> {
  static constexpr int kIndex = 5;
  static constexpr std::string_view kName = "snapshots (Snapshots)";
};
template <>
struct CapabilityInfo<SplitBatch> {
  static constexpr int kIndex = 6;
  static constexpr std::string_view kName = "a split over processes (SplitBatch)";
};
inline constexpr int kNumCapabilities = 7;

}  // namespace ige
