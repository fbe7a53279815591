#pragma once
/// The seven skills of ROMAN as scripted controllers. A skill's plan is a list of waypoints for
/// the tool centre point (plus gripper yaw and a speed cap) and gripper events, computed from the
/// skills' *perceived* object positions (scenes/roman/perception.hpp). Plans are closed loop: the
/// waypoints that depend on the object the skill works on follow its estimate while the skill
/// approaches it (follow_estimate), and a grasp that closes on nothing goes back to the approach
/// (the controller, scenes/roman/controller.cpp, does the retry).
#include "scenes/roman/components.hpp"

namespace ige::roman {

/// Physics body indices of what the skills grasp.
struct SkillBodies {
  int drawer = -1, door = -1, cover = -1, vial = -1, rack = -1;
};

/// Fills `s` with the plan of `skill` (0..6) from what the robot perceives now. `carried`: the
/// physics body the hand still holds rigidly from the interrupted plan (the cover, vial or rack;
/// -1 none); the plan first puts it down and lets go, as dropping it from the air would tip it
/// over.
void plan_skill(int skill, const comp::Perception& per, const comp::HandState& hand,
                const SkillBodies& bodies, comp::SkillState& s, int carried = -1);

/// Closed loop: while the skill has not taken hold of its object, moves its object-relative
/// waypoints (from the current one on) by how far the object's estimate moved since they were
/// planned; the waypoints of where it puts the object follow that place's estimate, and while a
/// rigid grasp holds the object, they also move against its perceived offset from the tool
/// centre point `tcp` (x, y), so the object ends over the place. Returns true when it moved them.
bool follow_estimate(const comp::Perception& per, const float tcp[3], comp::SkillState& s);

}  // namespace ige::roman
