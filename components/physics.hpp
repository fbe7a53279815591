#pragma once
/// Physics components: what the physics system writes back from Bullet after every step and what
/// controllers write for it to apply (joint commands, the grasp). Plain data; a Bullet body or
/// joint is a row index into the env's physics world (row b of an env's "bodies" table is
/// PhysicsWorlds body b, row j of its "joints" table joint slot j), never a pointer.
#include <cstdint>

namespace ige::comp {

/// World pose of a body's link frame (not its centre of mass): metres, unit quaternion (x, y, z,
/// w).
struct Pose {
  float pos[3] = {0, 0, 0};
  float quat[4] = {0, 0, 0, 1};
};
static_assert(sizeof(Pose) == 28);

/// A one-degree-of-freedom joint: position (rad or m) and velocity (rad/s or m/s).
struct JointState {
  float q = 0;
  float qd = 0;
};
static_assert(sizeof(JointState) == 8);

/// A grasp: the body `object` held by the multibody link `holder` (body indices), tied where they
/// were when it closed at `pivot` (world, m), holding at most `max_force` (N per constraint row;
/// beyond it the object slips). One per env, in the physics' "grasps" table. A controller takes
/// hold or lets go by writing it with `pending` = 1; the physics' apply_grasps system then makes
/// Bullet hold exactly this before the next step (the constraint made or dropped) and clears
/// `pending`. So every system after the controller's sees what the hand holds in that step.
struct Grasp {
  int32_t holder = -1;
  int32_t object = -1;  ///< -1: nothing held
  float pivot[3] = {0, 0, 0};
  float max_force = 0;
  uint32_t pending = 0;  ///< 1: written since apply_grasps last made Bullet agree
};
static_assert(sizeof(Grasp) == 28);

/// Take hold of `object` with `holder` at `pivot` (a Grasp request).
inline void take_hold(Grasp& g, int holder, int object, const float pivot[3], float max_force) {
  g = Grasp{holder, object, {pivot[0], pivot[1], pivot[2]}, max_force, 1};
}
/// Let go of what `g` holds (a request; nothing when it holds nothing).
inline void let_go(Grasp& g) {
  if (g.object >= 0 || g.pending) g = Grasp{-1, -1, {0, 0, 0}, 0, 1};
}

/// What a controller asks of a motorised joint: a velocity target (rad/s or m/s), tracked by the
/// joint's motor within its rated effort.
struct JointCommand {
  float velocity = 0;
};
static_assert(sizeof(JointCommand) == 4);

}  // namespace ige::comp
