#pragma once
/// BatchEnv: the VecEnv machinery every scene shares. It owns the World, the Schedule, the output
/// buffers and a per-env "episode" table (RNG stream, step clock and the step's action), and
/// appends two systems to the scene's own: the time limit (sets truncated) and the automatic reset
/// of finished envs.
///
/// A scene derives from it, creates its tables and systems in its constructor, then calls
/// finalize(). Its systems write observations, rewards and terminated flags through the spans
/// below; reset_env() puts one env back to its start state and writes its observation row.
#include <cstdint>
#include <span>
#include <vector>

#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "engine/schedule.hpp"
#include "engine/vecenv.hpp"
#include "engine/world.hpp"

namespace ige {

/// Per-env episode bookkeeping, in BatchEnv's "episode" table.
struct EpisodeClock {
  int32_t steps = 0;  ///< steps taken in the current episode, 0 after a reset
};
static_assert(sizeof(EpisodeClock) == 4);

/// The action of the step being taken, in BatchEnv's "episode" table: step() writes it before the
/// systems run, and a system that acts on it declares it in its reads.
struct Action {
  int32_t value = 0;
};
static_assert(sizeof(Action) == 4);

/// Tags for the output buffers, so systems can declare them in reads / writes. The accessors
/// below check them like columns (engine/access.hpp): inside a system, a mutable buffer needs its
/// tag in the system's writes, a read-only one in its reads or writes.
struct ObservationBuffer {};  ///< observations (obs_row, obs_buffer, observations())
struct RewardBuffer {};       ///< rewards
struct DoneBuffer {};         ///< the terminated flags (the scene's own episode ends)
struct TruncatedBuffer {};    ///< the truncated flags (written by the engine's time limit)

/// It offers Snapshots (unless the scene says state_outside_world() and does not replay episodes)
/// and SplitBatch; a scene offers its own capabilities in its constructor.
class BatchEnv : public VecEnv, public Snapshots, public SplitBatch {
 public:
  /// `max_episode_steps` > 0 truncates episodes that reach it; 0 means no time limit.
  BatchEnv(int num_envs, Executor& exec, int max_episode_steps);

  int num_envs() const override { return world_.num_envs(); }
  const EnvSpec& spec() const override { return spec_; }

  void reset(uint64_t seed) override;
  void reset_each(std::span<const uint64_t> seeds) override;
  void set_first_env(int first) override { first_env_ = first; }  // SplitBatch
  /// The global index of instance i (set_first_env's first + i): what a scene seeds by.
  uint64_t global_env(int i) const {
    return static_cast<uint64_t>(first_env_) + static_cast<uint64_t>(i);
  }
  void reset_next(int env) override;
  void step(std::span<const int32_t> actions) override;

  // Read-only views; inside a system they need the buffer's tag in its reads or writes.
  std::span<const float> observations() const override {
    check_access<ObservationBuffer>(false);
    return obs_;
  }
  std::span<const float> final_observations() const override {
    check_access<ObservationBuffer>(false);
    return final_obs_;
  }
  std::span<const float> rewards() const override {
    check_access<RewardBuffer>(false);
    return reward_;
  }
  std::span<const uint8_t> terminated() const override {
    check_access<DoneBuffer>(false);
    return terminated_;
  }
  std::span<const uint8_t> truncated() const override {
    check_access<TruncatedBuffer>(false);
    return truncated_;
  }

  uint64_t state_hash() const override;
  /// Memory per env: the World's rows and the step outputs, plus what a scene adds.
  virtual double bytes_per_env() const;

  /// Snapshots: the World's tables and the step outputs, plus what the scene keeps beside them
  /// (save_scene_state); not offered where the scene says state_outside_world(). A scene that
  /// rebuilds its outside state at every reset (replays_episodes) is saved as each env's World
  /// rows when its episode began and the actions since; a load replays them and checks that the
  /// replay ends in the saved rows.
  void save_state(ByteWriter& w) const override;
  void load_state(ByteReader& r) override;

  World& world() { return world_; }
  const World& world() const { return world_; }
  Schedule& schedule() { return schedule_; }
  int max_episode_steps() const { return max_episode_steps_; }

 protected:
  /// Puts env `env` in its start state (drawing from `rng`) and writes its observation row.
  virtual void reset_env(int env, Pcg32& rng) = 0;

  /// Empty when the World, the step outputs and save_scene_state hold the scene's whole state;
  /// else what lives elsewhere (then the env offers no Snapshots).
  virtual std::string state_outside_world() const { return ""; }
  /// True for a scene whose state outside the World (a physics engine's worlds) reset_env rebuilds
  /// from scratch, so that an env's state is a function of its World rows when its episode began
  /// and the actions since: snapshots then replay episodes (see save_state). Costs a copy of the
  /// env's rows per reset and one int per env per step; every system must be env-local.
  virtual bool replays_episodes() const { return false; }
  /// State the scene keeps outside the World that a later step reads (default: none).
  virtual void save_scene_state(ByteWriter&) const {}
  virtual void load_scene_state(ByteReader&) {}

  /// Call at the end of the scene's constructor: sizes the buffers, adds the engine systems,
  /// offers Snapshots where the scene's state allows.
  void finalize(Space obs_space, Space act_space, TaskInfo task);

  // Mutable buffers; inside a system each needs its tag in the system's writes.
  std::span<float> obs_row(int env) {
    check_access<ObservationBuffer>(true);
    return std::span<float>(obs_).subspan(static_cast<size_t>(env) * obs_dim_, obs_dim_);
  }
  std::span<float> obs_buffer() {
    check_access<ObservationBuffer>(true);
    return obs_;
  }
  std::span<float> reward_buffer() {
    check_access<RewardBuffer>(true);
    return reward_;
  }
  std::span<uint8_t> terminated_buffer() {
    check_access<DoneBuffer>(true);
    return terminated_;
  }
  /// The engine's time limit writes these; a scene that truncates by itself declares the tag.
  std::span<uint8_t> truncated_buffer() {
    check_access<TruncatedBuffer>(true);
    return truncated_;
  }
  /// This step's actions, the Action column: inside a system it needs Action in its reads.
  std::span<const Action> actions() const { return world_.column<Action>(episode_table_); }
  /// The per-env RNG streams: a write of the Pcg32 column (declare Pcg32 in writes).
  std::span<Pcg32> rngs() { return world_.column<Pcg32>(episode_table_); }
  /// The per-env step clocks: a read of the EpisodeClock column.
  std::span<const EpisodeClock> clocks() const {
    return world_.column<EpisodeClock>(episode_table_);
  }
  Executor& executor() { return exec_; }

 private:
  /// Keeps env i's last observation and starts its next episode.
  void finish_episode(int i);
  /// Starts env i's next episode from its own stream, its clock at 0.
  void restart_env(int i);
  /// Starts env i from `rng` (its stream from now on), its clock at 0.
  void start_env(int i, Pcg32 rng);
  /// Clears the step outputs (rewards, flags, final observations) after a reset of every env.
  void clear_outputs();
  /// replays_episodes: puts env i back to its episode's start rows and steps it through `log`.
  void replay_env(int i, const std::string& start, const std::vector<int32_t>& log);

  World world_;
  Schedule schedule_;
  Executor& exec_;
  TableId episode_table_;
  int max_episode_steps_;
  size_t obs_dim_ = 0;
  int first_env_ = 0;  // set_first_env
  EnvSpec spec_;
  std::vector<float> obs_, final_obs_, reward_;
  std::vector<uint8_t> terminated_, truncated_;
  // replays_episodes: per env, its World rows as its episode began and the actions since.
  bool replay_ = false;
  std::vector<std::string> episode_start_;
  std::vector<std::vector<int32_t>> episode_actions_;
};

}  // namespace ige
