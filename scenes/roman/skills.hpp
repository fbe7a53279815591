#pragma once
/// The seven skills of ROMAN as scripted controllers. A skill's plan is a list of waypoints for
/// the tool centre point (plus gripper yaw and a speed cap) and gripper events, computed from the
/// *perceived* object positions when the skill starts, so perception noise makes them miss as it
/// would on a robot. The controller (roman_env.cpp) tracks the waypoints with a damped
/// least-squares IK velocity command and closes / opens the binary gripper at the events.
#include "components/roman.hpp"

namespace ige::roman {

/// Physics body indices of what the skills grasp.
struct SkillBodies {
  int drawer = -1, door = -1, cover = -1, vial = -1, rack = -1;
};

/// Fills `s` with the plan of `skill` (0..6) from what the robot perceives now.
void plan_skill(int skill, const comp::Perception& per, const comp::HandState& hand,
                const SkillBodies& bodies, comp::SkillState& s);

}  // namespace ige::roman
