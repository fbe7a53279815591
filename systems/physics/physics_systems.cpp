#include "systems/physics/physics_systems.hpp"

#include <cmath>
#include <utility>

#include "engine/error.hpp"

namespace ige::physics {

using comp::JointCommand;
using comp::JointState;
using comp::Pose;

PhysicsTables register_tables(World& world, const PhysicsWorlds& phys) {
  PhysicsTables t;
  t.bodies = world.create_table<Pose>("bodies", phys.num_bodies());
  t.joints = world.create_table<JointState, JointCommand>("joints", phys.num_joints());
  return t;
}

void write_back(const PhysicsWorlds& phys, World& world, PhysicsTables t, int env) {
  const size_t u = static_cast<size_t>(env);
  phys.read_poses(env, world.column<Pose>(t.bodies).data() + u * phys.num_bodies());
  phys.read_joints(env, world.column<JointState>(t.joints).data() + u * phys.num_joints());
}

std::vector<SystemDesc> substep_systems(PhysicsWorlds& phys, World& world, PhysicsTables t) {
  std::vector<SystemDesc> s;
  // Joint commands: each motorised joint tracks its velocity target within its rated effort.
  s.push_back(SystemDesc{
      .name = "apply_joint_commands",
      .reads = ids<JointCommand>(),
      .writes = ids<BulletState>(),
      .fn =
          [&phys, &world, t](int b, int e) {
            const auto cmd = std::as_const(world).column<JointCommand>(t.joints);
            const size_t nj = static_cast<size_t>(phys.num_joints());
            for (int i = b; i < e; ++i)
              for (size_t j = 0; j < nj; ++j)
                phys.set_joint_velocity_target(i, static_cast<int>(j),
                                               cmd[static_cast<size_t>(i) * nj + j].velocity);
          },
      .grain = 1,
  });
  s.push_back(SystemDesc{
      .name = "physics_step",
      .reads = {},
      .writes = ids<BulletState>(),
      .fn =
          [&phys](int b, int e) {
            for (int i = b; i < e; ++i) phys.step(i);
          },
      .grain = 1,
  });
  // Write-back after every step: what Bullet holds and the components say agree.
  s.push_back(SystemDesc{
      .name = "write_back",
      .reads = ids<BulletState>(),
      .writes = ids<Pose, JointState>(),
      .fn =
          [&phys, &world, t](int b, int e) {
            for (int i = b; i < e; ++i) {
              write_back(phys, world, t, i);
              // A body thrown to infinity would otherwise surface as a broken BVH in vision.
              const comp::Pose* p = std::as_const(world).column<Pose>(t.bodies).data() +
                                    static_cast<size_t>(i) * phys.num_bodies();
              for (int k = 0; k < phys.num_bodies(); ++k)
                IGE_ASSERT(std::isfinite(p[k].pos[0] + p[k].pos[1] + p[k].pos[2]),
                           "a body's pose is not finite: the simulation blew up");
            }
          },
      .grain = 1,
  });
  return s;
}

}  // namespace ige::physics
