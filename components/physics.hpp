#pragma once
/// Physics components: what the physics system writes back from Bullet after every step and what
/// controllers write for it to apply. Plain data; a Bullet body or joint is a row index into the
/// env's physics world (row b of an env's "bodies" table is PhysicsWorlds body b, row j of its
/// "joints" table joint slot j), never a pointer.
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

/// What a controller asks of a motorised joint: a velocity target (rad/s or m/s), tracked by the
/// joint's motor within its rated effort.
struct JointCommand {
  float velocity = 0;
};
static_assert(sizeof(JointCommand) == 4);

}  // namespace ige::comp
