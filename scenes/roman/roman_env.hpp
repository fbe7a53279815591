#pragma once
/// The ROMAN lab gating environment (ROMAN.md): a Franka Panda in Bullet, seven scripted skills,
/// one decision per simulated second. Each decision picks a skill (Discrete(7) in ROMAN's order);
/// the skill's controller then runs for `decision_steps` physics steps at `physics_hz`, after which
/// the robot perceives the scene, the object-of-interest (OI) states are read off the physics and
/// the observation is written.
///
/// Observation (41 floats): ROMAN's 28 values (hand position, hand velocity, two finger forces,
/// the perceived positions of drawer handle, box cover, door handle, rack, vial and button, the
/// button flag, the distance to the start / 1.5 m) then the seven OI booleans and six visibility
/// flags (vial, rack, drawer_handle, box_cover, door_handle, button).
///
/// Skills (scenes/roman/skills.hpp) plan waypoints from the *perceived* positions when they start
/// and track them with a damped-least-squares IK velocity controller; a skill selected again at
/// the next decision goes on where it was, another one starts afresh (the gripper lets go).
/// Grasping: the fingers close on the object by friction; a grasp constraint (Bullet fixed or
/// point constraint, max 150 N) is created only once both finger pads touch the object, and
/// removed when the gripper opens.
///
/// ECS layout: per env, a "bodies" table (one row per Bullet body: its pose, written back every
/// physics step), a "joints" table (joint states and motor commands) and a "robot" table (hand,
/// skill controller, perception, OI states, task progress).
#include <memory>
#include <string>
#include <vector>

#include "components/physics.hpp"
#include "components/roman.hpp"
#include "engine/batch_env.hpp"
#include "scenes/roman/lab.hpp"
#include "scenes/scene_args.hpp"

namespace ige::physics {
class PhysicsWorlds;
}
namespace ige::vision {
class VisionSystem;
}

namespace ige::roman {

inline constexpr int kNumSkills = 7;
enum Skill { kPull, kPickDrop, kRotateOpen, kPickPlace, kPickInsert, kPush, kButton };
const char* skill_name(int skill);
/// The OI state names, in comp::ObjectsOfInterest order.
const char* oi_name(int k);
inline constexpr int kNumOi = 7;
inline constexpr int kObsDim = 28 + kNumOi + comp::kNumPerceived;

/// The scene's configuration: a struct of defaults that flags override.
struct Config {
  int case_id = 7;            ///< 1..7 (ROMAN.md's task cases)
  double noise_cm = 0;        ///< std of the Gaussian noise on perceived positions, 0..2 cm
  int decision_steps = 1000;  ///< physics steps per decision
  int physics_hz = 1000;      ///< physics rate
  int control_every = 10;     ///< physics steps per controller update (100 Hz by default)
  bool dense_reward = false;  ///< add 0.1 per sub-task newly done (ROMAN's dense term)
  double episode_s = 240;     ///< episode limit, simulated seconds
  std::string urdf;           ///< the Panda URDF (default: assets/panda/panda.urdf)
  /// Perceive with the Embree ray-cast camera (systems/vision) when this build has it; false:
  /// the ground-truth seam (true_visibility) with the same noise model.
  bool use_vision = true;
  int max_episode_steps() const;
};

/// Reads --case, --noise-cm, --decision-steps, --physics-hz, --dense-reward, --episode-s, --urdf.
Config parse_config(const SceneArgs& args);
/// The URDF shipped in the repository.
std::string default_urdf_path();

/// The skill ROMAN's task needs next in this state (the oracle policy): the first sub-task of
/// the chain that is not done, then Button again (which returns home) for case 7.
int oracle_action(const comp::ObjectsOfInterest& oi);

class RomanEnv final : public BatchEnv {
 public:
  RomanEnv(const Config& config, int num_envs, Executor& exec);
  ~RomanEnv() override;

  const Config& config() const { return cfg_; }

  double normalized_return(double episode_return) const override;
  bool is_success(double episode_return) const override;
  void state_keys(std::span<uint64_t> out) const override;
  std::string state_text(int env) const override;
  const SceneGeometry* geometry() const override;
  double bytes_per_env() const override;

  /// Current OI states, perception and skill (after an auto-reset: of the new episode).
  const comp::ObjectsOfInterest& oi(int env) const;
  const comp::Perception& perception(int env) const;
  const comp::HandState& hand(int env) const;
  const comp::SkillState& skill(int env) const;
  /// What the last step ended in, before any auto-reset (what `rollout` prints).
  const comp::ObjectsOfInterest& oi_after_step(int env) const;
  const comp::Perception& perception_after_step(int env) const;
  int skill_after_step(int env) const;

  /// Ground truth read from the physics: the true positions of the six perceived objects and
  /// whether each can be seen (used by the perception seam and by tests).
  void true_positions(int env, float out[comp::kNumPerceived][3]) const;
  void true_visibility(int env, uint8_t out[comp::kNumPerceived]) const;
  /// Joint position of the drawer (m), door (rad) and button (m).
  float drawer_q(int env) const;
  float door_q(int env) const;
  float button_q(int env) const;
  /// Body poses of env `env` (PhysicsWorlds numbering).
  std::span<const comp::Pose> body_poses(int env) const;

  physics::PhysicsWorlds& physics() { return *phys_; }
  /// The ray-cast camera system, or null (not built, or use_vision off).
  const vision::VisionSystem* vision() const { return vision_.get(); }
  const Lab& lab() const { return lab_; }

  /// Runs `steps` raw Bullet steps on every world (the bench's baseline), in parallel.
  void raw_physics_steps(int steps);
  /// Physics steps taken by all envs since construction.
  uint64_t physics_steps() const;
  /// Time each env's Bullet step (the bench's share of raw stepping in the engine's own run).
  void set_physics_timing(bool on) { time_physics_ = on; }
  /// Seconds spent inside Bullet's stepSimulation, summed over envs, since timing was switched on.
  double physics_seconds() const;
  /// Seconds of all per-env work of the scene's systems (skills, physics, perception, OI states,
  /// observation), summed over envs, since timing was switched on.
  double env_work_seconds() const;

 private:
  void reset_env(int env, Pcg32& rng) override;
  void add_systems();
  void start_skill(int env, int skill);
  void simulate(int env);
  void control(int env);
  void perceive(int env, Pcg32& rng);
  void evaluate(int env);
  void observe(int env);
  void read_back(int env);
  void compute_oi(int env, comp::ObjectsOfInterest& oi) const;

  class Geometry;
  Config cfg_;
  Lab lab_;
  std::unique_ptr<physics::PhysicsWorlds> phys_;
  std::unique_ptr<Geometry> geometry_;
  std::unique_ptr<vision::VisionSystem> vision_;
  TableId bodies_ = 0, joints_ = 0, robot_ = 0;
  int nb_ = 0, nj_ = 0;
  // Physics indices the controllers need.
  int arm_joint_[7] = {}, finger_joint_[2] = {}, hand_body_ = 0, finger_body_[2] = {};
  int drawer_joint_ = 0, door_joint_ = 0, button_joint_ = 0;
  int drawer_body_ = 0, door_body_ = 0, cover_body_ = 0, vial_body_ = 0, rack_body_ = 0;
  std::vector<comp::ObjectsOfInterest> last_oi_;
  std::vector<comp::Perception> last_per_;
  std::vector<int32_t> last_skill_;
  std::vector<uint64_t> steps_taken_;
  std::vector<double> physics_seconds_, work_seconds_;
  bool time_physics_ = false;
};

}  // namespace ige::roman

namespace ige {
/// The registry's entry point (scenes/registry.cpp).
std::unique_ptr<VecEnv> make_roman_env(const SceneArgs& args, int num_envs, Executor& exec);
}  // namespace ige
