#pragma once
/// ROMAN lab components: the task's objects of interest, what the robot perceives, the hand, and
/// the skill controller's progress. Plain data, no padding (the state hash reads the bytes).
#include <cstdint>

namespace ige::comp {

/// The seven binary object-of-interest states, in ROMAN's skill order (1 = done / true).
struct ObjectsOfInterest {
  uint8_t drawer_open = 0;    ///< drawer slid out >= 95 % of its travel
  uint8_t cover_removed = 0;  ///< the box cover is off the box, resting, not held
  uint8_t door_open = 0;      ///< cabinet door hinge >= 85 % open
  uint8_t rack_placed = 0;    ///< rack at the rack location (or further, on the conveyor), not held
  uint8_t vial_in_rack = 0;   ///< vial standing in the rack's holder, not held
  uint8_t rack_on_conveyor = 0;  ///< rack on the conveyor belt
  uint8_t button_pressed = 0;    ///< the button went past 80 % of its travel (latched)
  uint8_t home = 0;              ///< the hand is within 5 cm of where the episode started it
};
static_assert(sizeof(ObjectsOfInterest) == 8);

/// The six perceived objects, in this order everywhere (names in roman_env.hpp).
inline constexpr int kNumPerceived = 6;

/// What the robot knows of the objects: noisy positions (m, world) from the last time each was
/// seen (or the lab's map before that), and which are visible now.
struct Perception {
  float pos[kNumPerceived][3] = {};
  uint8_t visible[kNumPerceived] = {};
  uint8_t pad[2] = {};
};
static_assert(sizeof(Perception) == kNumPerceived * 12 + 8);

/// The hand (tool centre point): position (m) and velocity (m/s), finger contact forces (N), and
/// where the episode started it (for "back home" and ROMAN's distance-to-start value).
struct HandState {
  float pos[3] = {0, 0, 0};
  float vel[3] = {0, 0, 0};
  float finger_force[2] = {0, 0};
  float start[3] = {0, 0, 0};
  float start_distance = 0;  ///< |pos - start|, m
};
static_assert(sizeof(HandState) == 48);

inline constexpr int kMaxWaypoints = 16;

/// One step of a skill's plan.
enum class PhaseKind : uint8_t { kMove = 0, kGrasp = 1, kRelease = 2 };

/// The skill controller of one env: the skill running, its plan (waypoints computed from the
/// perceived positions when the skill started) and how far it got.
struct SkillState {
  int32_t skill = -1;  ///< 0..6, -1 = none yet
  int32_t phase = 0;   ///< index of the current waypoint, == num_phases when finished
  int32_t num_phases = 0;
  int32_t ticks_in_phase = 0;           ///< control ticks spent in the current phase
  float target[kMaxWaypoints][4] = {};  ///< x, y, z (m), yaw of the gripper (rad)
  float speed[kMaxWaypoints] = {};      ///< m/s cap while moving to the waypoint
  uint8_t kind[kMaxWaypoints] = {};     ///< PhaseKind
  uint8_t gripper_closed = 0;           ///< binary gripper command
  uint8_t grasp_rigid = 0;              ///< the skill's grasp keeps orientation (carried objects)
  int16_t grasp_object = -1;            ///< body the skill grasps (physics body index), -1 none
  int32_t decisions = 0;                ///< decisions this skill has run for
};
static_assert(sizeof(SkillState) == 360);

/// Per-env task bookkeeping: the case, and ROMAN's dense progress value.
struct TaskProgress {
  int32_t case_id = 7;
  float progress = 0;  ///< sub-tasks done, for the optional dense term
  float push_start_distance = 0;
  int32_t success = 0;
};
static_assert(sizeof(TaskProgress) == 16);

}  // namespace ige::comp
