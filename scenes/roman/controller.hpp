#pragma once
/// The skill controller (a system of the decision's substep loop, at `control_every` physics
/// steps): the running skill's waypoint logic (closed loop on the perceived estimates, grasp
/// retries), then the arm's joint velocity command from damped least squares on the TCP twist
/// and the binary gripper, written to JointCommand for the physics to apply. The grasp is data:
/// when both finger pads touch the skill's object the controller writes a Grasp of it (and lets
/// go of it, a Grasp of nothing, when the gripper opens); the physics' apply_grasps makes or drops
/// the constraint before the next step.
#include <span>

#include "components/physics.hpp"
#include "scenes/roman/components.hpp"
#include "scenes/roman/lab.hpp"
#include "scenes/roman/task.hpp"

namespace ige::roman {

/// One controller tick of env `env`: reads its joints, perception and the last step's contacts
/// (`phys`: touching, support_force), updates its skill and hand, writes its joint commands
/// (`cmd` indexed by joint slot) and takes hold or lets go (`grasp`).
void control_tick(const Lab& lab, const LabIds& ids, const physics::PhysicsWorlds& phys, int env,
                  std::span<const comp::JointState> joints, const comp::Perception& per,
                  comp::SkillState& s, comp::HandState& hand, std::span<comp::JointCommand> cmd,
                  comp::Grasp& grasp);

/// The TCP position of the arm's joint positions (m), from the arm model.
Eigen::Vector3f tcp_position(const Lab& lab, const LabIds& ids,
                             std::span<const comp::JointState> joints);

}  // namespace ige::roman
