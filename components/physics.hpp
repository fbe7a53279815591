#pragma once
/// Physics components: what the physics system writes back from Bullet after every step and what
/// controllers write for it to apply. Plain data; a Bullet body or joint is an index into the
/// env's physics world, never a pointer.
#include <cstdint>

namespace ige::comp {

/// World pose of a body's link frame (not its centre of mass): metres, unit quaternion (x, y, z,
/// w).
struct Pose {
  float pos[3] = {0, 0, 0};
  float quat[4] = {0, 0, 0, 1};
};
static_assert(sizeof(Pose) == 28);

/// Which body of the env's physics world an entity is (PhysicsWorlds::body_index).
struct BodyHandle {
  int32_t index = -1;
};
static_assert(sizeof(BodyHandle) == 4);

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

/// Which joint of the env's physics world an entity is (PhysicsWorlds::joint_index).
struct JointHandle {
  int32_t index = -1;
};
static_assert(sizeof(JointHandle) == 4);

}  // namespace ige::comp
