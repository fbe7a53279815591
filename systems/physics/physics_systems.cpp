#include "systems/physics/physics_systems.hpp"

#include <cmath>
#include <span>

#include "engine/env_system.hpp"
#include "engine/error.hpp"

namespace ige::physics {

using comp::Grasp;
using comp::JointCommand;
using comp::JointState;
using comp::Pose;

PhysicsTables register_tables(World& world, const PhysicsWorlds& phys) {
  PhysicsTables t;
  t.bodies = world.create_table<Pose>("bodies", phys.num_bodies());
  t.joints = world.create_table<JointState, JointCommand>("joints", phys.num_joints());
  t.grasps = world.create_table<Grasp>("grasps", 1);
  return t;
}

void write_back(const PhysicsWorlds& phys, World& world, PhysicsTables t, int env) {
  const size_t u = static_cast<size_t>(env);
  phys.read_poses(env, world.column<Pose>(t.bodies).data() + u * phys.num_bodies());
  phys.read_joints(env, world.column<JointState>(t.joints).data() + u * phys.num_joints());
  world.column<Grasp>(t.grasps)[u] = phys.grasp(env);
}

namespace {

// A grasp written since the last step: Bullet drops what it held and makes the new constraint.
void apply_grasps(PhysicsWorlds& phys, int env, Grasp& g) {
  if (!g.pending) return;
  phys.detach(env);
  g.pending = 0;
  if (g.object >= 0) phys.attach(env, g);
}

// Joint commands: each motorised joint tracks its velocity target within its rated effort.
void apply_joint_commands(PhysicsWorlds& phys, int env, std::span<const JointCommand> cmd) {
  for (size_t j = 0; j < cmd.size(); ++j)
    phys.set_joint_velocity_target(env, static_cast<int>(j), cmd[j].velocity);
}

void physics_step(PhysicsWorlds& phys, int env) {
  phys.step(env);
}

// Write-back after every step: what Bullet holds and the components say agree.
void write_back_step(PhysicsWorlds& phys, int env, std::span<Pose> poses,
                     std::span<JointState> joints) {
  phys.read_poses(env, poses.data());
  phys.read_joints(env, joints.data());
  // A body thrown to infinity would otherwise surface as a broken BVH in vision.
  for (const Pose& p : poses)
    IGE_ASSERT(std::isfinite(p.pos[0] + p.pos[1] + p.pos[2]),
               "a body's pose is not finite: the simulation blew up");
}

}  // namespace

std::vector<SystemDesc> substep_systems(PhysicsWorlds& phys, World& world) {
  const auto tag = ids<BulletState>();
  std::vector<SystemDesc> s;
  s.push_back(env_system(world, "apply_grasps", apply_grasps, phys, {.writes = tag}));
  s.push_back(
      env_system(world, "apply_joint_commands", apply_joint_commands, phys, {.writes = tag}));
  s.push_back(env_system(world, "physics_step", physics_step, phys, {.writes = tag}));
  s.push_back(env_system(world, "write_back", write_back_step, phys, {.reads = tag}));
  return s;
}

}  // namespace ige::physics
