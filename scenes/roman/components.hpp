#pragma once
/// ROMAN's own components, kept with the scene (no other layer uses them; what the physics shares
/// with the scene is in components/physics.hpp): the task's objects of interest, what the robot
/// perceives, the hand, the skill controller's progress and the gating network's own noise
/// stream. Plain data, no padding (the state hash reads the bytes). They keep the namespace of
/// every component, ige::comp.
#include <cstdint>

#include "engine/rng.hpp"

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

/// The six perceived objects, in this order everywhere (names in scenes/roman/lab.hpp).
inline constexpr int kNumPerceived = 6;

/// What the robot knows of the objects. `pos`: the skills' estimate of each object's position
/// (m, world): the mean of the noisy measurements since it last moved (the lab's map plus noise
/// before it was seen), over `samples` measurements. `seen`: the true position at the last frame
/// that showed the object (the lab's map before), the gating network's exteroceptive state before
/// its own noise. `visible`: what the last camera frame shows. `in_hand`: the object the hand
/// holds (-1 none), whose estimate is filtered in the hand's frame (`in_hand_rel`, m): it moves
/// with the hand, so its measurements keep averaging while it is carried, seen or not.
struct Perception {
  float pos[kNumPerceived][3] = {};
  float seen[kNumPerceived][3] = {};
  float in_hand_rel[3] = {};
  uint16_t samples[kNumPerceived] = {};
  uint8_t visible[kNumPerceived] = {};
  int8_t in_hand = -1;
  uint8_t pad = 0;
};
static_assert(sizeof(Perception) == kNumPerceived * 27 + 14);

/// The camera's raw output per perceived object at its last frame: pixels that show it (0 when
/// perception runs on the ground-truth back end, which has no image).
struct CameraView {
  uint32_t pixels[kNumPerceived] = {};
  uint32_t frames = 0;   ///< frames taken this episode
  uint32_t updates = 0;  ///< perception updates this episode (a frame every frame_every)
};
static_assert(sizeof(CameraView) == 4 * kNumPerceived + 8);

/// The gating network's observation-noise stream (the robustness test's sigma), apart from the
/// env's main stream so that observation noise never changes what the skills perceive.
struct GatingNoise {
  Pcg32 rng;
};
static_assert(sizeof(GatingNoise) == 16);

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

inline constexpr int kMaxWaypoints = 24;

/// One step of a skill's plan.
/// kSetDown: down at the waypoint's speed until what the hand holds rests on something (or the
/// arm stalls), for an object a new skill found in the hand. kClose: close the empty fingers
/// (Button presses with them) and go on at once.
enum class PhaseKind : uint8_t { kMove = 0, kGrasp = 1, kRelease = 2, kSetDown = 3, kClose = 4 };

/// The skill controller of one env: the skill running, its plan and how far it got. Waypoints
/// with `relative` = k + 1 were planned from the estimate `basis[k]` of perceived object
/// `tracked[k]` (k = 0: the object the skill takes hold of; k = 1: where it puts it); when that
/// estimate moves, they move with it (closed loop). While a rigid grasp holds tracked[0], the
/// waypoints following tracked[1] also move against the held object's perceived offset from the
/// tool centre point, so the object, not the hand, ends over its goal; a held object blocked on
/// its way down onto the goal (on a holder's rim) is lifted and lowered again a few millimetres
/// aside, up to kMaxSearches times (a search, as a real insertion does). A grasp that closes on
/// nothing, or loses its object on the way, sends the plan back to `retry_phase` (at most
/// kMaxRetries times).
struct SkillState {
  int32_t skill = -1;  ///< 0..6, -1 = none yet
  int32_t phase = 0;   ///< index of the current waypoint, == num_phases when finished
  int32_t num_phases = 0;
  int32_t ticks_in_phase = 0;            ///< control ticks spent in the current phase
  float target[kMaxWaypoints][4] = {};   ///< x, y, z (m), yaw of the gripper (rad)
  float speed[kMaxWaypoints] = {};       ///< m/s cap while moving to the waypoint
  uint8_t kind[kMaxWaypoints] = {};      ///< PhaseKind
  uint8_t relative[kMaxWaypoints] = {};  ///< 0: fixed; k + 1: follows tracked[k]'s estimate
  float basis[2][3] = {};                ///< the estimates the relative waypoints were planned from
  int8_t tracked[2] = {-1, -1};          ///< perceived objects (Perception index), -1 none
  int8_t retry_phase = -1;               ///< where a missed grasp starts again, -1 none
  uint8_t retries = 0;                   ///< grasp retries so far in this skill
  uint8_t gripper_closed = 0;            ///< binary gripper command
  uint8_t grasp_rigid = 0;               ///< the skill's grasp keeps orientation (carried objects)
  uint8_t held = 0;                      ///< the current grasp attempt closed on its object
  uint8_t searches = 0;                  ///< placements tried again a little aside (blocked)
  int32_t grasp_object = -1;             ///< body the skill grasps (physics body index), -1 none
  int32_t decisions = 0;                 ///< decisions this skill has run for
  /// The held object's perceived offset from the tool centre point (x, y; m) that the waypoints
  /// following tracked[1] were last shifted against (0: planned with the object centred).
  float held_offset[2] = {0, 0};
};
static_assert(sizeof(SkillState) == 592);
inline constexpr int kMaxRetries = 3;
inline constexpr int kMaxSearches = 8;

/// Per-env task bookkeeping: the case, and ROMAN's dense progress value.
struct TaskProgress {
  int32_t case_id = 7;
  float progress = 0;  ///< sub-tasks done, for the optional dense term
  int32_t success = 0;
};
static_assert(sizeof(TaskProgress) == 12);

/// What an episode's last step ended in (OI states, perception, skill), kept across the
/// automatic reset for what `rollout` prints and for is_success: the "robot_final" table's row.
struct EpisodeEnd {
  ObjectsOfInterest oi;
  Perception perception;
  SkillState skill;
};
static_assert(sizeof(EpisodeEnd) ==
              sizeof(ObjectsOfInterest) + sizeof(Perception) + sizeof(SkillState));

}  // namespace ige::comp
