#pragma once
/// DeepSea, the reference scene: read this file and deepsea.cpp to learn how a scene is built.
///
/// An N x N grid; the agent starts top-left and every step moves it one row down. Two variants:
///  - bsuite: deepmind/bsuite's environments/deep_sea.py exactly. Actions 0/1 mean left/right
///    per cell through a random mapping (a coin flip per cell, drawn with numpy's legacy
///    RandomState(mapping_seed).binomial(1, 0.5, [N, N]), which we reproduce bit for bit), or
///    1 = right everywhere with randomize_actions = false. +1 for a right move in the last column,
///    a cost of 0.01 / N for every right move, left clamps at column 0; episodes of exactly N
///    steps (row == N after the last); the "bad episode" flag; optional stochastic version (right
///    fails with probability 1/N; N(0, 1) reward noise at the two end cells of the last row).
///    Observation: the one-hot N x N grid, all zeros after the last step.
///  - paper: IGE-LLMs' variant. 0 = down, 1 = down-right (clamped at the right edge). The episode
///    ends on entering the bottom row (N - 1 steps; 1 step when N = 1): +1 at the bottom-right
///    cell, -1 at any other bottom cell. Observation: (agent x, agent y, goal x, goal y) / (N - 1).
///
/// ECS layout: the N x N grid cells are shared entities (one table, stored once, with each
/// cell's action mapping and kind); every env instance owns one agent row (position, bad-episode
/// flag, one-hot index) in one per-env table holding the agents of all envs.
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "components/grid.hpp"
#include "engine/batch_env.hpp"
#include "scenes/scene_args.hpp"
#include "scenes/scene_info.hpp"

namespace ige::deepsea {

enum class Variant { kBsuite, kPaper };

/// Smallest env range worth a task. A DeepSea step costs about 1.6 ns per env (its systems run as
/// one fused pass, one fork and join), so a second thread pays only past about 10,000 envs
/// (measured, `ige bench deepsea --variant paper --size 64`, 2-core EPYC, env-steps/s at 1 / 2
/// threads with a grain of 2048: 4,096 envs 6.3e8 / 4.9e8, 8,192 6.4e8 / 6.1e8, 12,288 6.5e8
/// / 7.2e8, 16,384 6.3e8 / 8.0e8). Ranges up to this run on the calling thread.
inline constexpr int kGrain = 8192;

/// The scene's configuration: a struct of defaults that flags override.
struct Config {
  Variant variant = Variant::kPaper;
  int size = 8;                      ///< N, 1 .. kMaxSize
  bool randomize_actions = true;     ///< bsuite: per-cell random action mapping
  uint32_t mapping_seed = 0;         ///< bsuite: seed of the mapping (numpy RandomState)
  bool stochastic = false;           ///< bsuite: the "windy" version
  double unscaled_move_cost = 0.01;  ///< bsuite: cost of a right move, times N
  int max_episode_steps = 0;         ///< time limit (0: none; episodes end by themselves)
  /// Smallest env range per task (kGrain; no flag): tests lower it so that a small batch is
  /// split over threads too.
  int grain = kGrain;
};
inline constexpr int kMaxSize = 4096;

/// The config the flags give, read through the scene's one flag table (deepsea.cpp).
Config parse_config(const SceneArgs& args);
/// DeepSea's registry entry: those flags, its training defaults, its maker.
const SceneInfo& scene_info();
const char* variant_name(Variant v);

/// bsuite's action mapping: cell (r, c) -> the action index meaning "right".
std::vector<uint8_t> bsuite_action_mapping(int size, uint32_t mapping_seed);

/// The grid as flat boxes (deepsea_geometry.cpp): open rows light, traps red, the goal green,
/// the agent blue where the last step left it (four cells wide for N >= 128).
class DeepSeaEnv;
std::unique_ptr<SceneGeometry> make_geometry(const DeepSeaEnv& env);

/// Capabilities (engine/capabilities.hpp): StateKeys (the cell), StateTexts, SceneGeometry, and
/// in the bsuite variant OneHotObservations, with the per-cell action mapping NamedActions.
class DeepSeaEnv final : public BatchEnv,
                         public StateKeys,
                         public StateTexts,
                         public NamedActions,
                         public OneHotObservations {
 public:
  DeepSeaEnv(const Config& config, int num_envs, Executor& exec);

  const Config& config() const { return cfg_; }

  bool is_success(int env, double episode_return) const override;
  /// Rows kept on the optimal (diagonal) path / N (comp::PathRows): 1 exactly when the episode
  /// followed it to the goal's paid move, 1 / N (paper) or 0 (bsuite) when it left at once.
  double progress(int env) const override;
  void state_keys(std::span<uint64_t> out) const override;
  std::string state_text(int env) const override;
  /// bsuite: per env, the index of "left" then of "right" in its current cell (the cell's mapping).
  void named_actions(std::span<int32_t> out) const override;
  /// bsuite: the cell of each env's 1 (its OneHotIndex); the paper variant's 4 floats are not.
  void one_hot_columns(std::span<int32_t> out) const override;
  /// The action index that moves env `env` right from its current cell (down-right: always 1).
  int32_t right_action(int env) const;

  /// The agents' current positions (a finished env has already been reset to (0, 0)).
  std::span<const comp::GridPosition> positions() const;
  /// Where env `env` was after the last step, before any auto-reset (what `rollout` prints);
  /// bsuite's row is N after an episode's last step.
  comp::GridPosition position_after_step(int env) const;
  /// bsuite's bad-episode flag after the last step, before any auto-reset.
  bool bad_episode_after_step(int env) const;
  const comp::GridCell& cell(int row, int col) const;

  /// Return of an optimal policy and of the worst one (for normalisation).
  double optimal_return() const { return task().optimal_return; }
  double worst_return() const { return task().worst_return; }

 private:
  void reset_env(int env, Pcg32& rng) override;
  void save_scene_state(ByteWriter& w) const override;
  void load_scene_state(ByteReader& r) override;
  void add_systems();

  Config cfg_;
  TableId cells_ = 0, agents_ = 0;
  std::vector<comp::GridPosition> last_pos_;
  std::vector<uint8_t> last_bad_;
  std::vector<int32_t> last_path_;  // the finished episode's PathRows (read by progress)
  std::unique_ptr<SceneGeometry> geometry_;
};

}  // namespace ige::deepsea
