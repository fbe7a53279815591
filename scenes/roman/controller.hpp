#pragma once
/// The skill controller (a system of the decision's substep loop, at `control_every` physics
/// steps): the running skill's waypoint logic (closed loop on the perceived estimates, grasp
/// retries), then the arm's joint velocity command from damped least squares on the TCP twist
/// and the binary gripper, written to JointCommand for the physics to apply. Grasp constraints
/// are made when both finger pads touch the skill's object and dropped when the gripper opens.
#include "components/physics.hpp"
#include "components/roman.hpp"
#include "scenes/roman/lab.hpp"
#include "scenes/roman/task.hpp"

namespace ige::roman {

/// One controller tick of env `env`: reads its joints and perception, updates its skill and hand,
/// writes its joint commands (`cmd` indexed by joint slot), and makes or drops the grasp.
void control_tick(const Lab& lab, const LabIds& ids, physics::PhysicsWorlds& phys, int env,
                  const comp::JointState* joints, const comp::Perception& per, comp::SkillState& s,
                  comp::HandState& hand, comp::JointCommand* cmd);

/// The TCP position of the arm's joint positions (m), from the arm model.
Eigen::Vector3f tcp_position(const Lab& lab, const LabIds& ids, const comp::JointState* joints);

}  // namespace ige::roman
