#pragma once
/// The physics system library's ECS side (Madrona's registerTypes / setupTasks): the tables the
/// physics reads and writes, and its four substep systems, apply grasps -> apply joint commands
/// -> step -> write back, which a scene puts in its substep loop (Schedule::add_substeps)
/// between its own members. Each is a free function over the components it names
/// (engine/env_system.hpp).
///
/// Tables (per env): "bodies", one row per PhysicsWorlds body (Pose); "joints", one row per joint
/// slot (JointState written back, JointCommand read: the velocity target of motorised joints);
/// "grasps", one row (Grasp: what the env's grasp holds, written by a scene's controller, made
/// real by apply_grasps).
#include <vector>

#include "components/physics.hpp"
#include "engine/schedule.hpp"
#include "engine/world.hpp"
#include "systems/physics/physics.hpp"

namespace ige::physics {

/// Tag for what Bullet holds beyond the components (velocities, contacts, forces, constraints): a
/// system that calls PhysicsWorlds declares it (reads for a contact query, writes for a force or
/// a step), so the schedule orders it against the step.
struct BulletState {};

struct PhysicsTables {
  TableId bodies = 0;
  TableId joints = 0;
  TableId grasps = 0;
};

/// Creates the "bodies", "joints" and "grasps" tables sized for `phys`.
PhysicsTables register_tables(World& world, const PhysicsWorlds& phys);

/// apply_grasps (a pending Grasp -> Bullet's constraint made or dropped), apply_joint_commands
/// (JointCommand -> motors), physics_step (one dt), write_back (Bullet -> Pose, JointState), in
/// that order, as substep-loop members. `phys` and `world` must outlive the schedule they go
/// into.
std::vector<SystemDesc> substep_systems(PhysicsWorlds& phys, World& world);

/// Writes env `env`'s Pose, JointState and Grasp rows from Bullet (after a reset or a teleport).
void write_back(const PhysicsWorlds& phys, World& world, PhysicsTables t, int env);

}  // namespace ige::physics
