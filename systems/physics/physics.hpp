#pragma once
/// The physics system: one Bullet btMultiBodyDynamicsWorld per env instance, built from a plain
/// description (WorldSpec), stepped at a fixed rate. Bullet stays inside this library: callers see
/// bodies and joints as indices and exchange poses and joint states as components.
///
/// Worlds are independent, so different envs may be stepped from different threads at the same
/// time; all calls for one env must come from one thread at a time. Collision shapes are built
/// once and shared by every world (they are read-only during a step).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "components/physics.hpp"
#include "engine/geometry.hpp"

namespace ige::physics {

/// Primitive collision shapes: the scene-geometry vocabulary (engine/geometry.hpp), so vision and
/// render draw a body's primitives with the kind the physics built them from.
using ige::ShapeKind;

struct Primitive {
  ShapeKind kind = ShapeKind::kBox;
  float size[3] = {0, 0, 0};
  float pos[3] = {0, 0, 0};      ///< in the owning link / body frame, metres
  float quat[4] = {0, 0, 0, 1};  ///< (x, y, z, w)
};

enum class JointType : uint8_t { kFixed, kRevolute, kPrismatic };

/// One link of a multibody and the joint that connects it to its parent.
struct LinkSpec {
  std::string name;
  int parent = -1;  ///< index of the parent link in the same multibody, -1 = the base
  JointType joint = JointType::kFixed;
  float axis[3] = {0, 0, 1};        ///< joint axis in this link's frame
  float origin_pos[3] = {0, 0, 0};  ///< this link's frame in the parent's frame at q = 0
  float origin_quat[4] = {0, 0, 0, 1};
  float lower = 0, upper = 0;     ///< joint limits (rad or m), used when lower < upper
  float max_velocity = 0;         ///< rad/s or m/s (0: no limit)
  float max_effort = 0;           ///< motor effort, Nm or N (0: no motor)
  float mass = 0;                 ///< kg
  float com[3] = {0, 0, 0};       ///< centre of mass in the link frame
  float inertia[3] = {0, 0, 0};   ///< principal inertia at the COM, axes of the link frame
  std::vector<Primitive> shapes;  ///< collision shapes in the link frame
  float friction = 0.8f;
  /// Kinematic multibodies: this link meeting static geometry (deeper than 1 mm), or a dynamic
  /// body that could not get out of its way (4 mm deep: a door against its stop), undoes its
  /// multibody's joint motion of that step, so the chain stalls there as furniture would stop a
  /// dynamic arm (a kinematic link otherwise passes through static bodies). A rigid body this
  /// link holds by a grasp counts as part of it (a held vial pressed onto a holder's rim).
  bool stops_at_static = false;
  /// Dynamic multibodies: this link collides with static bodies. Off for a link its joint keeps
  /// clear of them (a drawer sliding 5 mm over the table), so Bullet sets up no contact rows for
  /// a gap that never closes.
  bool meets_static = true;
};

/// A tree of links on a base; a fixed base (mass 0) does not move.
struct MultiBodySpec {
  std::string name;
  float base_pos[3] = {0, 0, 0};
  float base_quat[4] = {0, 0, 0, 1};
  bool fixed_base = true;
  float base_mass = 0;
  float base_com[3] = {0, 0, 0};
  float base_inertia[3] = {0, 0, 0};
  std::vector<Primitive> base_shapes;
  float base_friction = 0.8f;
  std::vector<LinkSpec> links;
  /// May fall asleep when at rest (Bullet's island deactivation); contacts and grasps wake it.
  bool can_sleep = false;
  /// Not dynamically simulated: each step every revolute / prismatic joint moves by its velocity
  /// target (set_joint_velocity_target, clamped to max_velocity) times dt, clamped into [lower,
  /// upper]; the base stays where it was put. Revolute joints are position-exact. A prismatic
  /// joint with max_effort > 0 is a force-limited gripper: it stops advancing in the commanded
  /// direction while the contact force on its link against that direction exceeds max_effort.
  /// The links are kinematic bodies (infinite mass; Bullet takes their velocity from the pose
  /// change, so contacts push dynamic bodies), with no contacts with static bodies or other
  /// kinematic ones (neither could respond) and no joint forces (add_joint_force is ignored).
  /// read_joints reports the velocity actually integrated (0 at a limit or a stopped finger).
  bool kinematic = false;
};

/// A single rigid body; mass 0 makes it static.
struct RigidBodySpec {
  std::string name;
  float mass = 0;
  float pos[3] = {0, 0, 0};  ///< pose of the body frame (= its centre of mass)
  float quat[4] = {0, 0, 0, 1};
  std::vector<Primitive> shapes;
  float friction = 0.8f;
  float rolling_friction = 0.0f;
  /// May fall asleep when at rest; contacts, grasps and set_body_linear_velocity wake it.
  bool can_sleep = false;
};

struct WorldSpec {
  float gravity = -9.81f;  ///< along world z
  float dt = 0.001f;       ///< seconds per step (1 kHz by default)
  int solver_iterations = 10;
  /// Friction of contacts with a multibody link (the furniture's jointed parts, a dynamic arm) as
  /// Bullet's implicit cone (true, its default) or as two separate friction rows (false:
  /// SOLVER_DISABLE_IMPLICIT_CONE_FRICTION, a pyramid; cheaper, slightly anisotropic). Contacts
  /// between rigid bodies always take two rows.
  bool cone_friction = true;
  /// Seconds a body must stay at rest before it may fall asleep (Bullet's own default: 2 s). The
  /// rigid bodies' timer is Bullet's process-wide gDeactivationTime: every PhysicsWorlds of a
  /// process must use the same value (asserted).
  float sleep_after_s = 0.3f;
  /// With a kinematic multibody: a step in which every dynamic body is asleep, nothing is grasped
  /// and no kinematic link is within 2 cm of a dynamic body only moves the kinematic links (no
  /// Bullet step; the result is what the step would give: no contact can start there).
  bool skip_quiet_steps = true;
  /// A rigid body held by a kinematic link keeps colliding with the links touching it (the
  /// fingers); false (the default): those pairs are not collided while it is held, a welded grasp
  /// (grasp.cpp says why). true is an ablation.
  bool kinematic_grasp_collides = false;
  std::vector<MultiBodySpec> multibodies;
  std::vector<RigidBodySpec> bodies;
};

/// Parses a URDF file with urdfdom into a fixed-base multibody spec (links in URDF order, parents
/// before children). Box, cylinder and sphere collisions are kept; meshes are refused. Throws
/// ige::UsageError naming the file when it does not parse or uses what is not supported.
MultiBodySpec load_urdf(const std::string& path);
/// The same from a URDF's text (`path` names it in errors).
MultiBodySpec parse_urdf(const std::string& xml, const std::string& path);

/// The physics worlds of all env instances.
class PhysicsWorlds {
 public:
  PhysicsWorlds(const WorldSpec& spec, int num_envs);
  ~PhysicsWorlds();
  PhysicsWorlds(const PhysicsWorlds&) = delete;
  PhysicsWorlds& operator=(const PhysicsWorlds&) = delete;

  int num_envs() const;
  float dt() const;
  /// Bodies: every multibody's base and links (in spec order), then the rigid bodies.
  int num_bodies() const;
  /// Joints: one slot per multibody link (fixed ones included, they just do nothing).
  int num_joints() const;
  int body_index(int multibody, int link) const;  ///< link -1 = the base
  int rigid_body_index(int body) const;
  int joint_index(int multibody, int link) const;

  /// Back to the spec's start: joints at 0 (clamped into limits), bodies at their spec poses, all
  /// velocities, motor targets, forces and grasps cleared.
  void restore_initial(int env);
  /// A fresh Bullet world for env `env`, as the constructor builds it, then restore_initial: no
  /// contact cache, broadphase pair, solver warm start or sleep timer survives, so what follows
  /// depends only on what is set from here on (a resume replays an episode from it).
  void rebuild(int env);
  void set_joint_position(int env, int joint, float q);
  void set_body_pose(int env, int rigid_body, const float pos[3], const float quat[4]);
  /// After set_joint_position / set_body_pose: updates the multibodies' link transforms.
  void sync_transforms(int env);

  /// Velocity target of a joint's motor (joints with max_effort > 0).
  void set_joint_velocity_target(int env, int joint, float velocity);
  /// A force or torque on a joint for the next step only (springs).
  void add_joint_force(int env, int joint, float force);
  /// Sets a rigid body's linear velocity (world frame, m/s) and wakes it.
  void set_body_linear_velocity(int env, int rigid_body, const float v[3]);
  void body_linear_velocity(int env, int rigid_body, float out[3]) const;

  /// One step of dt.
  void step(int env);
  /// Steps of env `env` so far that took the quiet path (WorldSpec::skip_quiet_steps).
  uint64_t skipped_steps(int env) const;
  /// The bare loop a raw Bullet program would run: stepSimulation `steps` times, nothing else
  /// (kinematic joints do not move).
  void raw_step(int env, int steps);

  /// Link-frame world poses of every body, out[num_bodies()].
  void read_poses(int env, comp::Pose* out) const;
  /// Joint positions and velocities, out[num_joints()] (0 for fixed joints).
  void read_joints(int env, comp::JointState* out) const;

  /// Whether bodies a and b have a contact point (distance <= 1 mm) after the last step.
  bool touching(int env, int body_a, int body_b) const;
  /// Sum of the normal contact forces (N) on body `body` in the last step.
  float contact_force(int env, int body) const;

  /// Grasp: ties `g.object` to the multibody link `g.holder` where they are now. A rigid body is
  /// welded to the holder (it keeps its orientation: a carried object); a link of a dynamic
  /// multibody is tied at the point `g.pivot` (world) only and turns about it (a handle on a
  /// joint). `g.max_force` (N) bounds what the grasp holds: each constraint row is clamped there
  /// (N, or N m for the orientation rows), beyond it the object slips; the grasp never breaks by
  /// itself, so grasp() stays `g` until detach. The holder may be a link of a kinematic or a
  /// dynamic multibody. Returns false if the env already holds a grasp. A scene does not call
  /// this: it writes the Grasp component, and the apply_grasps system calls it
  /// (physics_systems.hpp).
  bool attach(int env, const comp::Grasp& g);
  void detach(int env);
  /// What the env's grasp holds (object -1: none).
  const comp::Grasp& grasp(int env) const;
  /// The upward push (N, world z) on body `body` in the last step from every body but those of
  /// `holder`'s multibody: what a wrist force sensor feels when the object the holder grasps is
  /// set down on something. 0 for body -1.
  float support_force(int env, int body, int holder) const;

  /// Approximate bytes of Bullet state per env (worlds, bodies, constraints).
  size_t bytes_per_env() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ige::physics
