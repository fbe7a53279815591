#pragma once
/// The ROMAN scene's configuration: a struct of defaults that flags override.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenes/scene_args.hpp"
#include "scenes/scene_info.hpp"

namespace ige::roman {

/// How the Panda is simulated. kKinematic (default, the model every ROMAN result was trained
/// in): the joints integrate the velocity commands within their limits and the links move as
/// kinematic bodies, objects stay dynamic, physics at 400 Hz (the fast model, about 11x the
/// decisions/s; its links pass through static furniture and shove what they touch: README.md,
/// ROMAN lab). kDynamic: a Bullet multibody driven by joint velocity motors within their rated
/// efforts (the full model, kept to validate the fast one).
enum class ArmMode { kDynamic, kKinematic };
const char* arm_mode_name(ArmMode m);

struct Config {
  int case_id = 7;              ///< 1..7 (ROMAN.md's task cases)
  double noise_cm = 0;          ///< gating observation noise (the robustness axis), 0..2 cm
  double skill_noise_cm = 0.5;  ///< noise on what the skills perceive (ROMAN's 0.5 cm), 0..2 cm
  /// Physics steps per decision; 0: the physics rate (one decision per simulated second).
  int decision_steps = 0;
  /// Physics rate in Hz; 0: the arm model's (default_physics_hz: 1000 dynamic, 400 kinematic).
  int physics_hz = 0;
  int control_every = 0;      ///< physics steps per controller update; 0: the rate's 100 Hz
  int perceive_every = 0;     ///< physics steps per perception update; 0: the rate's 10 Hz
  int frame_every = 5;        ///< perception updates per camera frame (2 Hz), plus one per decision
  bool dense_reward = false;  ///< add 0.1 per sub-task newly done (ROMAN's dense term)
  /// false (--observation booleans): the gating observation's 22 continuous values (hand
  /// position, velocity, finger forces, the six object positions, the distance to the start) are
  /// 0 and no gating noise is drawn; the button flag, OI booleans and visibility flags stay. An
  /// ablation: what the robustness test's noise axis acts on.
  bool continuous_observation = true;
  double episode_s = 240;  ///< episode limit, simulated seconds
  ArmMode arm = ArmMode::kKinematic;
  std::string urdf;  ///< the Panda URDF (default: assets/panda/panda.urdf)
  /// Perceive visibility with the Embree ray-cast camera (systems/vision) when this build has it;
  /// false: the ground-truth rule (perception.hpp), the same anchors and noise.
  bool use_vision = true;
  /// The camera's image in pixels (an object is visible from 4 pixels at 160 x 120, scaled with
  /// the image's area).
  int camera_width = 160, camera_height = 120;
  /// The drawer, door and button links collide with static bodies (the table, which their joints
  /// hold them clear of); -1: the arm model's (true for the full model, false for the fast one).
  int furniture_static_contacts = -1;
  /// Ablations of the fast (kinematic) arm's two contact shortcuts, for --arm kinematic only.
  /// kinematic_stall false: the hand, fingers, forearm and a held body no longer stop where they
  /// meet static furniture (they pass through it, as the links nearer the base always do) or push
  /// a jointed part (a door) past its stop.
  /// kinematic_weld false: the fingers keep colliding with a body they hold (its grasp is still
  /// the fixed constraint, now fought by the infinite-mass pads' contacts).
  bool kinematic_stall = true;
  bool kinematic_weld = true;
  /// This config with every 0 above replaced by its default for the arm model (RomanEnv keeps
  /// the resolved one).
  Config resolved() const;
  int max_episode_steps() const;  ///< of the resolved config
};

/// The physics rate of an arm model: 1000 Hz for the full (dynamic) model, as ROMAN; 400 Hz for
/// the fast (kinematic) one, whose rigid grasps and kinematic links need no finer step (its oracle
/// grid at 200 to 1000 Hz: README, ROMAN lab).
int default_physics_hz(ArmMode arm);

/// The config the flags give, read through the scene's one flag table (config.cpp: each flag's
/// name, type, range, default and help, once; the registry refuses any other flag). Rates not
/// given stay 0, the contacts -1 (the arm model's defaults, see Config::resolved).
Config parse_config(const SceneArgs& args);
/// The same table's flags as help shows them (SceneInfo::flags).
std::vector<SceneFlag> scene_flags();
/// SceneInfo::args_of_revision: the flags that make a run of an older revision compute with the
/// defaults it was trained with.
SceneArgs args_of_revision(const std::string& revision, SceneArgs args);
/// The URDF shipped in the repository.
std::string default_urdf_path();
/// The task variant of case `case_id` (TaskInfo::variant: "case3").
std::string case_variant(int case_id);
/// SceneInfo::run_fields: the case, the noises, the arm model and the perception of `c` (as the
/// env resolved them), named as here beside the flags they come from.
nlohmann::json resolved_fields(const Config& c);

}  // namespace ige::roman
