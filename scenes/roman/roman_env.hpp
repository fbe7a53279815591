#pragma once
/// The ROMAN lab gating environment (ROMAN.md): a Franka Panda in Bullet, seven scripted skills,
/// one decision per simulated second. Each decision picks a skill (Discrete(7) in ROMAN's order);
/// the decision then runs as systems over every env:
///
///   act (start or continue the skill) -> substep loop x decision_steps [ control (every
///   control_every) -> lab_forces -> apply_grasps -> apply_joint_commands -> physics_step ->
///   write_back -> button_latch -> perceive (every perceive_every) ] -> evaluate (OI, reward,
///   termination) -> observe (the gating observation, with the gating noise).
///
/// Each system is a free function over the components it takes (systems.cpp). The physics
/// systems come from systems/physics (physics_systems.hpp); the controller, the perception and
/// the task live in controller.cpp, perception.cpp and task.cpp. The hand's grasp is data: the
/// controller writes the "grasps" row, apply_grasps makes the constraint.
///
/// Observation (41 floats; --observation booleans sets the continuous 22 to 0): ROMAN's 28 values
/// (hand position, hand velocity, two finger forces, the positions of drawer handle, box cover,
/// door handle, rack, vial and button where the camera last saw them plus the gating noise N(0,
/// --noise-cm) drawn fresh at every decision, the button flag, the distance to the start / 1.5 m)
/// then the seven OI booleans and six visibility flags (vial, rack, drawer_handle, box_cover,
/// door_handle, button).
///
/// ECS layout, per env: "bodies" (Pose per Bullet body) and "joints" (JointState, JointCommand
/// per joint slot), written by the physics systems; "grasps" (the hand's Grasp); "robot" (hand,
/// skill, perception, camera view, OI states, task progress, the gating-noise stream);
/// "robot_final" (EpisodeEnd: OI, perception and skill of the episode's last step, kept across
/// the auto-reset for rollouts). ROMAN's own components are in components.hpp.
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "components/physics.hpp"
#include "engine/batch_env.hpp"
#include "scenes/roman/components.hpp"
#include "scenes/roman/config.hpp"
#include "scenes/roman/lab.hpp"
#include "scenes/roman/task.hpp"
#include "scenes/scene_info.hpp"
#include "systems/physics/physics_systems.hpp"

namespace ige::vision {
class VisionSystem;
}

namespace ige::roman {

inline constexpr int kObsDim = 28 + kNumOi + comp::kNumPerceived;
class Perceiver;
class LabGeometry;

/// Capabilities (engine/capabilities.hpp): StateKeys (OI states and visibility), StateTexts,
/// SceneGeometry (the lab, geometry.hpp), and BatchEnv's Snapshots (replayed episodes) and
/// SplitBatch.
class RomanEnv final : public BatchEnv, public StateKeys, public StateTexts {
 public:
  RomanEnv(const Config& config, int num_envs, Executor& exec);
  ~RomanEnv() override;

  const Config& config() const { return cfg_; }

  /// From the task state the episode ended in (task_success), not from the return.
  bool is_success(int env, double episode_return) const override;
  /// The case's sub-tasks done when the episode ended (task_progress).
  double progress(int env) const override;
  void state_keys(std::span<uint64_t> out) const override;
  std::string state_text(int env) const override;
  double bytes_per_env() const override;
  /// The World's hash plus the camera's (images, pixel counts) when it runs.
  uint64_t state_hash() const override;

  /// Current OI states, perception and skill (after an auto-reset: of the new episode).
  const comp::ObjectsOfInterest& oi(int env) const;
  const comp::Perception& perception(int env) const;
  const comp::CameraView& camera_view(int env) const;
  const comp::HandState& hand(int env) const;
  const comp::SkillState& skill(int env) const;
  /// What the hand holds (the "grasps" row: object -1 none).
  const comp::Grasp& grasp(int env) const;
  /// What the last step ended in, before any auto-reset (what `rollout` prints).
  const comp::ObjectsOfInterest& oi_after_step(int env) const;
  const comp::Perception& perception_after_step(int env) const;
  int skill_after_step(int env) const;

  /// Ground truth: whether each perceived object can be seen by the ground-truth rule, and the
  /// true anchor positions (tests compare the camera and the estimates against them).
  void true_visibility(int env, uint8_t out[comp::kNumPerceived]) const;
  void true_positions(int env, float out[comp::kNumPerceived][3]) const;
  /// Body poses and joint states of env `env` (PhysicsWorlds numbering).
  std::span<const comp::Pose> body_poses(int env) const;
  std::span<const comp::JointState> joint_states(int env) const;

  physics::PhysicsWorlds& physics() { return *phys_; }
  const LabIds& indices() const { return ids_; }
  /// The ray-cast camera system, or null (not built, or --perception truth).
  const vision::VisionSystem* vision() const;
  const Lab& lab() const { return lab_; }

  /// Runs `steps` raw Bullet steps on every world (the bench's baseline), in parallel.
  void raw_physics_steps(int steps);

  /// What the lab's systems (systems.cpp) reach beside the components they take: the scene's
  /// data, the physics (contact queries, forces), the perception and this env's step outputs.
  struct Ctx {
    RomanEnv& env;
    const Config& cfg;
    const Lab& lab;
    const LabIds& ids;
    physics::PhysicsWorlds& phys;
    const Perceiver& perceiver;
    std::span<float> obs_row(int i) { return env.obs_row(i); }
    float& reward(int i) { return env.reward_buffer()[static_cast<size_t>(i)]; }
    uint8_t& terminated(int i) { return env.terminated_buffer()[static_cast<size_t>(i)]; }
  };

 private:
  void reset_env(int env, Pcg32& rng) override;
  /// Bullet's worlds and Embree's scenes are not in the World, but reset_env builds the env's
  /// Bullet world afresh and the camera keeps nothing across episodes, so a snapshot replays
  /// each env's episode (BatchEnv::replays_episodes).
  bool replays_episodes() const override { return true; }
  // Read-only views of an env's physics rows (only the physics' write-back writes them).
  const comp::Pose* poses(int env) const;
  const comp::JointState* joints(int env) const;

  Config cfg_;
  Lab lab_;
  std::unique_ptr<physics::PhysicsWorlds> phys_;
  LabIds ids_;
  physics::PhysicsTables pt_;
  TableId robot_ = 0, final_ = 0;
  std::unique_ptr<LabGeometry> geometry_;
  std::unique_ptr<Perceiver> perceiver_;
  std::unique_ptr<Ctx> ctx_;
};

}  // namespace ige::roman

namespace ige::roman {
/// ROMAN's registry entry (scenes/registry.cpp): its flags, training defaults and maker.
const SceneInfo& scene_info();
}  // namespace ige::roman
