#pragma once
// Inside the physics library only (physics.hpp is its face): one env's Bullet world and the
// state every part of PhysicsWorlds shares. Each concern has its file: building the worlds and
// their state in and out (world.cpp), the kinematic arm model (kinematic.cpp), stepping with its
// quiet steps (step.cpp), grasps (grasp.cpp) and contact queries (contacts.cpp).
#include <btBulletDynamicsCommon.h>

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <memory>
#include <vector>

#include "systems/physics/physics.hpp"

namespace ige::physics {

inline btVector3 v3(const float* p) {
  return btVector3(p[0], p[1], p[2]);
}
inline btQuaternion q4(const float* q) {
  return btQuaternion(q[0], q[1], q[2], q[3]);
}

// One env's world: Bullet's objects plus the handles this library hands out.
struct EnvWorld {
  std::unique_ptr<btDefaultCollisionConfiguration> config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  std::vector<std::unique_ptr<btMultiBody>> mbs;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;
  std::vector<std::unique_ptr<btMultiBodyConstraint>> limits;
  std::vector<std::unique_ptr<btRigidBody>> rigids;
  std::vector<std::unique_ptr<btDefaultMotionState>> motion_states;
  std::vector<btMultiBodyJointMotor*> motors;  // per joint slot, null without a motor
  std::vector<std::unique_ptr<btMultiBodyJointMotor>> motor_store;
  std::vector<btCollisionObject*> body_objects;  // per body index
  // Kinematic multibodies: one kinematic rigid body per base / link with shapes (per body index,
  // null elsewhere); their btMultiBody is not in the world, it only does the forward kinematics.
  std::vector<std::unique_ptr<btRigidBody>> kin_store;
  std::vector<btRigidBody*> kin_body;
  // Per joint slot of a kinematic multibody: velocity target, velocity integrated in the last
  // step, and the contact force along the joint axis on its link in the last step (grippers).
  std::vector<float> kin_target, kin_qd, kin_push;
  std::vector<float> kin_prev;  // joint positions before the step's motion (to undo it)
  // The grasp: a multibody constraint (dynamic holder, or a dynamic multibody link held by a
  // kinematic holder through a world target moved with it every step), or a rigid-body
  // constraint (a rigid body held by a kinematic holder).
  std::unique_ptr<btMultiBodyConstraint> grasp;
  std::unique_ptr<btTypedConstraint> grasp_typed;
  btRigidBody* grasp_follow = nullptr;  // kinematic holder that moves grasp's world target
  btVector3 grasp_pivot_in_holder{0, 0, 0};
  comp::Grasp held;  // what the grasp holds (object -1: none)
  // A kinematic holder's rigid grasp of a rigid body: the held body and the holder's links that
  // touched it when the grasp closed (tagged kGraspPart; grasp_near_callback skips their pairs).
  std::vector<btCollisionObject*> grasp_parts;
  // Whether the last step took the quiet path (PhysicsWorlds::step).
  bool quiet = false;
  uint64_t skipped = 0;  // steps that took the quiet path
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
};

struct PhysicsWorlds::Impl {
  WorldSpec spec;
  int num_envs = 0;
  std::vector<int> mb_body_offset, mb_joint_offset;
  int rigid_body_offset = 0, bodies = 0, joints = 0;
  // Shared shapes: one compound per multibody link / base / rigid body, with the link-frame to
  // COM-frame shift applied (Bullet's multibody and rigid frames are COM frames).
  std::vector<std::unique_ptr<btCollisionShape>> shape_store;
  std::vector<btCollisionShape*> body_shape;  // per body index, may be null (no collision)
  std::vector<btVector3> body_com;            // link-frame COM offset per body index
  std::vector<std::unique_ptr<EnvWorld>> envs;
  bool any_kinematic = false;
  bool any_static_stop = false;  // a kinematic link has stops_at_static
  // Per body index: the joint slot of a force-limited kinematic prismatic link, else -1.
  std::vector<int> gripper_slot;
  bool any_gripper = false;

  // Multibody and link of a body index (link -1 = base); false past the multibodies.
  bool locate(int body, int& m, int& link) const {
    for (size_t k = 0; k < mb_body_offset.size(); ++k) {
      int local = body - mb_body_offset[k] - 1;
      if (local >= -1 && local < static_cast<int>(spec.multibodies[k].links.size())) {
        m = static_cast<int>(k);
        link = local;
        return true;
      }
    }
    return false;
  }
  bool kinematic_body(int body) const {
    int m = 0, link = 0;
    return locate(body, m, link) && spec.multibodies[static_cast<size_t>(m)].kinematic;
  }

  // A compound of `prims` (owned by shape_store), shifted by `com` (may be null); null when empty.
  btCollisionShape* make_compound(const std::vector<Primitive>& prims, const float* com);

  void build_env(EnvWorld& w);
  // Removes every object from w's world (before its parts are destroyed).
  void tear_down(EnvWorld& w) const;
  // A kinematic multibody's bodies at its present joint positions; `teleport`: also as their
  // previous pose, so Bullet sees no motion in the next step.
  void place_kinematic(EnvWorld& w, size_t m, bool teleport) const;
  // Before a step: kinematic joints integrated, their bodies and a followed grasp target moved.
  void kinematic_prestep(EnvWorld& w) const;
  bool quiet(const EnvWorld& w) const;
  void quiet_step(EnvWorld& w) const;
  // After a step: grasps held by kinematic links re-armed, gripper contact forces measured.
  void kinematic_poststep(EnvWorld& w) const;
};

// The collision objects of a rigid grasp by a kinematic link (the held body and the links
// touching it) carry this user index 3; grasp_near_callback (grasp.cpp) does not collide their
// pairs.
inline constexpr int kGraspPart = 1;
void grasp_near_callback(btBroadphasePair& pair, btCollisionDispatcher& d,
                         const btDispatcherInfo& info);

}  // namespace ige::physics
