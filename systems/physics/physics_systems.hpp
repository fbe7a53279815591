#pragma once
/// The physics system library's ECS side (Madrona's registerTypes / setupTasks): the tables the
/// physics writes back into, and its three substep systems, apply commands -> step -> write back,
/// which a scene puts in its substep loop (Schedule::add_substeps) between its own members.
///
/// Tables (per env): "bodies", one row per PhysicsWorlds body (Pose); "joints", one row per joint
/// slot (JointState written back, JointCommand read: the velocity target of motorised joints).
#include <vector>

#include "components/physics.hpp"
#include "engine/schedule.hpp"
#include "engine/world.hpp"
#include "systems/physics/physics.hpp"

namespace ige::physics {

/// Tag for what Bullet holds beyond the components (velocities, contacts, forces, grasps): a
/// system that calls PhysicsWorlds declares it, so the schedule orders it against the step.
struct BulletState {};

struct PhysicsTables {
  TableId bodies = 0;
  TableId joints = 0;
};

/// Creates the "bodies" and "joints" tables sized for `phys`.
PhysicsTables register_tables(World& world, const PhysicsWorlds& phys);

/// apply_joint_commands (JointCommand -> motors), physics_step (one dt), write_back (Bullet ->
/// Pose, JointState), in that order, as substep-loop members. `phys` and `world` must outlive the
/// schedule they go into.
std::vector<SystemDesc> substep_systems(PhysicsWorlds& phys, World& world, PhysicsTables t);

/// Writes env `env`'s Pose and JointState rows from Bullet (after a reset or a teleport).
void write_back(const PhysicsWorlds& phys, World& world, PhysicsTables t, int env);

}  // namespace ige::physics
