// Bullet multibody worlds, one per env instance (see physics.hpp).
#include "systems/physics/physics.hpp"

#include <btBulletDynamicsCommon.h>

#include <BulletDynamics/ConstraintSolver/btFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <BulletDynamics/Featherstone/btMultiBodyPoint2Point.h>
#include <LinearMath/btQuickprof.h>
#include <algorithm>
#include <mutex>

#include "engine/error.hpp"

namespace ige::physics {
namespace {

btVector3 v3(const float* p) {
  return btVector3(p[0], p[1], p[2]);
}
btQuaternion q4(const float* q) {
  return btQuaternion(q[0], q[1], q[2], q[3]);
}

// Bullet's default profiler keeps global per-thread trees; a no-op hook keeps worlds stepped
// from many threads independent (and saves its cost).
void no_profile_enter(const char*) {}
void no_profile_leave() {}

btCollisionShape* make_primitive(const Primitive& p) {
  switch (p.kind) {
    case ShapeKind::kBox:
      return new btBoxShape(btVector3(p.size[0], p.size[1], p.size[2]));
    case ShapeKind::kSphere:
      return new btSphereShape(p.size[0]);
    case ShapeKind::kCapsule:
      return new btCapsuleShapeZ(p.size[0], 2.0f * p.size[2]);
    case ShapeKind::kCylinder:
      return new btCylinderShapeZ(btVector3(p.size[0], p.size[0], p.size[2]));
  }
  return nullptr;
}

}  // namespace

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
  btMatrix3x3 grasp_frame_in_holder = btMatrix3x3::getIdentity();
  bool grasp_rigid = false;
  int grasp_body = -1;
  int grasp_holder_mb = -1;  // the holder's multibody
  // A kinematic holder's rigid grasp of a rigid body: the held body and the holder's links that
  // touched it when the grasp closed (tagged kGraspPart; grasp_near_callback skips their pairs).
  std::vector<btCollisionObject*> grasp_parts;
  // Whether the last step took the quiet path (PhysicsWorlds::step); with `carry`, a carry step,
  // the held body at `carry_rel` in its holder's frame.
  bool quiet = false;
  bool carry = false;
  btTransform carry_rel = btTransform::getIdentity();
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

  btCollisionShape* make_compound(const std::vector<Primitive>& prims, const float* com) {
    if (prims.empty()) return nullptr;
    auto* c = new btCompoundShape(/*enableDynamicAabbTree=*/prims.size() > 4);
    shape_store.emplace_back(c);
    btVector3 shift = com ? v3(com) : btVector3(0, 0, 0);
    for (const auto& p : prims) {
      btCollisionShape* s = make_primitive(p);
      shape_store.emplace_back(s);
      c->addChildShape(btTransform(q4(p.quat), v3(p.pos) - shift), s);
    }
    return c;
  }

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
  // The body a kinematic link holds rigidly (a rigid body), or null.
  const btRigidBody* rigid_held(const EnvWorld& w) const {
    return w.grasp_typed && w.grasp_rigid ? &w.grasp_typed->getRigidBodyB() : nullptr;
  }
  // After a step: grasps held by kinematic links re-armed, gripper contact forces measured.
  void kinematic_poststep(EnvWorld& w) const;
};

namespace {
// While a kinematic link holds a rigid body rigidly, the fixed constraint alone carries it, as a
// welded grasp: contacts between the infinite-mass fingers and the held body would fight the
// constraint every step (the body jitters in the grasp, the constraint's rows hit their limit)
// and squeeze it out of the hand, where a dynamic gripper's fingers give way. The pairs of
// objects tagged kGraspPart (user index 3) are not collided.
constexpr int kGraspPart = 1;
void grasp_near_callback(btBroadphasePair& pair, btCollisionDispatcher& d,
                         const btDispatcherInfo& info) {
  const auto* a = static_cast<const btCollisionObject*>(pair.m_pProxy0->m_clientObject);
  const auto* b = static_cast<const btCollisionObject*>(pair.m_pProxy1->m_clientObject);
  if (a->getUserIndex3() == kGraspPart && b->getUserIndex3() == kGraspPart) return;
  btCollisionDispatcher::defaultNearCallback(pair, d, info);
}
}  // namespace

void PhysicsWorlds::Impl::build_env(EnvWorld& w) {
  // The collision configuration is mostly memory pools (manifolds, algorithms); a rebuilt world
  // keeps its env's, which every object's removal has emptied.
  if (!w.config) w.config = std::make_unique<btDefaultCollisionConfiguration>();
  w.dispatcher = std::make_unique<btCollisionDispatcher>(w.config.get());
  w.dispatcher->setNearCallback(grasp_near_callback);
  w.broadphase = std::make_unique<btDbvtBroadphase>();
  w.solver = std::make_unique<btMultiBodyConstraintSolver>();
  w.world = std::make_unique<btMultiBodyDynamicsWorld>(w.dispatcher.get(), w.broadphase.get(),
                                                       w.solver.get(), w.config.get());
  w.world->setGravity(btVector3(0, 0, spec.gravity));
  w.world->getSolverInfo().m_numIterations = spec.solver_iterations;
  if (!spec.cone_friction)
    w.world->getSolverInfo().m_solverMode |= SOLVER_DISABLE_IMPLICIT_CONE_FRICTION;
  w.body_objects.assign(static_cast<size_t>(bodies), nullptr);
  w.kin_body.assign(static_cast<size_t>(bodies), nullptr);
  w.motors.assign(static_cast<size_t>(joints), nullptr);
  w.kin_target.assign(static_cast<size_t>(joints), 0.0f);
  w.kin_qd.assign(static_cast<size_t>(joints), 0.0f);
  w.kin_push.assign(static_cast<size_t>(joints), 0.0f);
  w.kin_prev.assign(static_cast<size_t>(joints), 0.0f);

  const int kStatic = btBroadphaseProxy::StaticFilter;
  const int kAll = btBroadphaseProxy::AllFilter;
  for (size_t m = 0; m < spec.multibodies.size(); ++m) {
    const MultiBodySpec& ms = spec.multibodies[m];
    const int n = static_cast<int>(ms.links.size());
    auto mb = std::make_unique<btMultiBody>(n, ms.base_mass, v3(ms.base_inertia), ms.fixed_base,
                                            ms.can_sleep);
    mb->setSleepTimeout(spec.sleep_after_s);
    btTransform base(q4(ms.base_quat), v3(ms.base_pos));
    mb->setBaseWorldTransform(base * btTransform(btQuaternion::getIdentity(), v3(ms.base_com)));
    for (int i = 0; i < n; ++i) {
      const LinkSpec& l = ms.links[static_cast<size_t>(i)];
      const float* pcom = l.parent < 0 ? ms.base_com : ms.links[static_cast<size_t>(l.parent)].com;
      // The joint frame (= this link's frame at q = 0) seen from the parent's COM frame, and this
      // link's COM from its joint frame; Bullet wants the rotation parent -> this.
      btQuaternion rot_parent_to_this = q4(l.origin_quat).inverse();
      btVector3 parent_com_to_pivot = v3(l.origin_pos) - v3(pcom);
      btVector3 pivot_to_com = v3(l.com);
      btVector3 inertia = v3(l.inertia);
      switch (l.joint) {
        case JointType::kRevolute:
          mb->setupRevolute(i, l.mass, inertia, l.parent, rot_parent_to_this, v3(l.axis),
                            parent_com_to_pivot, pivot_to_com, true);
          break;
        case JointType::kPrismatic:
          mb->setupPrismatic(i, l.mass, inertia, l.parent, rot_parent_to_this, v3(l.axis),
                             parent_com_to_pivot, pivot_to_com, true);
          break;
        case JointType::kFixed:
          mb->setupFixed(i, l.mass, inertia, l.parent, rot_parent_to_this, parent_com_to_pivot,
                         pivot_to_com);
          break;
      }
    }
    mb->finalizeMultiDof();
    mb->setHasSelfCollision(false);
    mb->setLinearDamping(0.0f);
    mb->setAngularDamping(0.0f);
    mb->setMaxCoordinateVelocity(20.0f);
    if (ms.kinematic) {
      // Kinematic bodies collide with dynamic ones only: against static or kinematic bodies no
      // contact could move anything.
      const int kKin = btBroadphaseProxy::KinematicFilter;
      for (int i = -1; i < n; ++i) {
        int body = mb_body_offset[m] + 1 + i;
        btCollisionShape* shape = body_shape[static_cast<size_t>(body)];
        if (!shape) continue;
        btRigidBody::btRigidBodyConstructionInfo info(0, nullptr, shape);
        info.m_friction = i < 0 ? ms.base_friction : ms.links[static_cast<size_t>(i)].friction;
        auto rb = std::make_unique<btRigidBody>(info);
        rb->setCollisionFlags(rb->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
        rb->setActivationState(DISABLE_DEACTIVATION);
        rb->setUserIndex(body);
        const bool stops = i >= 0 && ms.links[static_cast<size_t>(i)].stops_at_static;
        w.world->addRigidBody(rb.get(), kKin, stops ? kAll ^ kKin : kAll ^ (kStatic | kKin));
        w.body_objects[static_cast<size_t>(body)] = rb.get();
        w.kin_body[static_cast<size_t>(body)] = rb.get();
        w.kin_store.push_back(std::move(rb));
      }
      w.mbs.push_back(std::move(mb));
      continue;
    }
    w.world->addMultiBody(mb.get());

    // Colliders: the base and every link with shapes.
    for (int i = -1; i < n; ++i) {
      int body = mb_body_offset[m] + 1 + i;
      btCollisionShape* shape = body_shape[static_cast<size_t>(body)];
      if (!shape) continue;
      auto col = std::make_unique<btMultiBodyLinkCollider>(mb.get(), i);
      col->setCollisionShape(shape);
      col->setFriction(i < 0 ? ms.base_friction : ms.links[static_cast<size_t>(i)].friction);
      col->setUserIndex(body);
      const bool fixed = i < 0 && ms.fixed_base;
      const bool meets_static = i < 0 || ms.links[static_cast<size_t>(i)].meets_static;
      w.world->addCollisionObject(col.get(), fixed ? kStatic : btBroadphaseProxy::DefaultFilter,
                                  fixed || !meets_static ? kAll ^ kStatic : kAll);
      if (i < 0)
        mb->setBaseCollider(col.get());
      else
        mb->getLink(i).m_collider = col.get();
      w.body_objects[static_cast<size_t>(body)] = col.get();
      w.colliders.push_back(std::move(col));
    }
    // Limits and motors.
    for (int i = 0; i < n; ++i) {
      const LinkSpec& l = ms.links[static_cast<size_t>(i)];
      if (l.joint == JointType::kFixed) continue;
      if (l.lower < l.upper) {
        auto lim = std::make_unique<btMultiBodyJointLimitConstraint>(mb.get(), i, l.lower, l.upper);
        w.world->addMultiBodyConstraint(lim.get());
        w.limits.push_back(std::move(lim));
      }
      if (l.max_effort > 0) {
        auto motor =
            std::make_unique<btMultiBodyJointMotor>(mb.get(), i, 0, 0.0f, l.max_effort * spec.dt);
        w.world->addMultiBodyConstraint(motor.get());
        w.motors[static_cast<size_t>(mb_joint_offset[m] + i)] = motor.get();
        w.motor_store.push_back(std::move(motor));
      }
    }
    w.mbs.push_back(std::move(mb));
  }
  for (size_t r = 0; r < spec.bodies.size(); ++r) {
    const RigidBodySpec& rs = spec.bodies[r];
    int body = rigid_body_offset + static_cast<int>(r);
    btCollisionShape* shape = body_shape[static_cast<size_t>(body)];
    btVector3 inertia(0, 0, 0);
    if (rs.mass > 0) shape->calculateLocalInertia(rs.mass, inertia);
    auto ms = std::make_unique<btDefaultMotionState>(btTransform(q4(rs.quat), v3(rs.pos)));
    btRigidBody::btRigidBodyConstructionInfo info(rs.mass, ms.get(), shape, inertia);
    info.m_friction = rs.friction;
    info.m_rollingFriction = rs.rolling_friction;
    auto rb = std::make_unique<btRigidBody>(info);
    rb->setUserIndex(body);
    if (!rs.can_sleep) rb->setActivationState(DISABLE_DEACTIVATION);
    if (rs.mass > 0)
      w.world->addRigidBody(rb.get());
    else
      w.world->addRigidBody(rb.get(), kStatic, kAll ^ kStatic);
    w.body_objects[static_cast<size_t>(body)] = rb.get();
    w.rigids.push_back(std::move(rb));
    w.motion_states.push_back(std::move(ms));
  }
}

PhysicsWorlds::PhysicsWorlds(const WorldSpec& spec, int num_envs)
    : impl_(std::make_unique<Impl>()) {
  static std::once_flag once;
  std::call_once(once, [&spec] {
    btSetCustomEnterProfileZoneFunc(no_profile_enter);
    btSetCustomLeaveProfileZoneFunc(no_profile_leave);
    gDeactivationTime = spec.sleep_after_s;
  });
  IGE_ASSERT(gDeactivationTime == spec.sleep_after_s,
             "every PhysicsWorlds of a process uses one sleep_after_s (Bullet keeps it global)");
  Impl& s = *impl_;
  s.spec = spec;
  s.num_envs = num_envs;
  for (const auto& ms : spec.multibodies) {
    s.mb_body_offset.push_back(s.bodies);
    s.mb_joint_offset.push_back(s.joints);
    s.bodies += 1 + static_cast<int>(ms.links.size());
    s.joints += static_cast<int>(ms.links.size());
    s.body_shape.push_back(s.make_compound(ms.base_shapes, ms.base_com));
    s.body_com.push_back(v3(ms.base_com));
    for (const auto& l : ms.links) {
      s.body_shape.push_back(s.make_compound(l.shapes, l.com));
      s.body_com.push_back(v3(l.com));
    }
  }
  s.rigid_body_offset = s.bodies;
  for (const auto& rs : spec.bodies) {
    IGE_ASSERT(!rs.shapes.empty(), "a rigid body needs a shape");
    s.body_shape.push_back(s.make_compound(rs.shapes, nullptr));
    s.body_com.push_back(btVector3(0, 0, 0));
    ++s.bodies;
  }
  s.gripper_slot.assign(static_cast<size_t>(s.bodies), -1);
  for (size_t m = 0; m < spec.multibodies.size(); ++m) {
    const MultiBodySpec& ms = spec.multibodies[m];
    if (!ms.kinematic) continue;
    s.any_kinematic = true;
    for (const auto& l : ms.links) s.any_static_stop = s.any_static_stop || l.stops_at_static;
    for (size_t i = 0; i < ms.links.size(); ++i)
      if (ms.links[i].joint == JointType::kPrismatic && ms.links[i].max_effort > 0) {
        s.gripper_slot[static_cast<size_t>(s.mb_body_offset[m] + 1) + i] =
            s.mb_joint_offset[m] + static_cast<int>(i);
        s.any_gripper = true;
      }
  }
  s.envs.resize(static_cast<size_t>(num_envs));
  for (auto& e : s.envs) {
    e = std::make_unique<EnvWorld>();
    s.build_env(*e);
  }
  for (int e = 0; e < num_envs; ++e) restore_initial(e);
}

void PhysicsWorlds::Impl::tear_down(EnvWorld& w) const {
  if (!w.world) return;
  if (w.grasp) w.world->removeMultiBodyConstraint(w.grasp.get());
  if (w.grasp_typed) w.world->removeConstraint(w.grasp_typed.get());
  for (auto& r : w.kin_store) w.world->removeRigidBody(r.get());
  for (auto& m : w.motor_store) w.world->removeMultiBodyConstraint(m.get());
  for (auto& l : w.limits) w.world->removeMultiBodyConstraint(l.get());
  for (auto& r : w.rigids) w.world->removeRigidBody(r.get());
  for (auto& c : w.colliders) w.world->removeCollisionObject(c.get());
  for (size_t m = 0; m < w.mbs.size(); ++m)
    if (!spec.multibodies[m].kinematic) w.world->removeMultiBody(w.mbs[m].get());
}

PhysicsWorlds::~PhysicsWorlds() {
  for (auto& w : impl_->envs) impl_->tear_down(*w);
}

void PhysicsWorlds::rebuild(int env) {
  Impl& s = *impl_;
  auto& slot = s.envs[static_cast<size_t>(env)];
  const uint64_t skipped = slot->skipped;
  s.tear_down(*slot);
  auto config = std::move(slot->config);
  slot.reset();
  slot = std::make_unique<EnvWorld>();
  slot->config = std::move(config);
  s.build_env(*slot);
  slot->skipped = skipped;
  restore_initial(env);
}

int PhysicsWorlds::num_envs() const {
  return impl_->num_envs;
}
float PhysicsWorlds::dt() const {
  return impl_->spec.dt;
}
int PhysicsWorlds::num_bodies() const {
  return impl_->bodies;
}
int PhysicsWorlds::num_joints() const {
  return impl_->joints;
}
int PhysicsWorlds::body_index(int m, int link) const {
  return impl_->mb_body_offset[static_cast<size_t>(m)] + 1 + link;
}
int PhysicsWorlds::rigid_body_index(int r) const {
  return impl_->rigid_body_offset + r;
}
int PhysicsWorlds::joint_index(int m, int link) const {
  return impl_->mb_joint_offset[static_cast<size_t>(m)] + link;
}

void PhysicsWorlds::restore_initial(int env) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  detach(env);
  for (size_t m = 0; m < w.mbs.size(); ++m) {
    btMultiBody* mb = w.mbs[m].get();
    const MultiBodySpec& ms = s.spec.multibodies[m];
    btTransform base(q4(ms.base_quat), v3(ms.base_pos));
    mb->setBaseWorldTransform(base * btTransform(btQuaternion::getIdentity(), v3(ms.base_com)));
    mb->setBaseVel(btVector3(0, 0, 0));
    mb->setBaseOmega(btVector3(0, 0, 0));
    for (int i = 0; i < mb->getNumLinks(); ++i) {
      const LinkSpec& l = ms.links[static_cast<size_t>(i)];
      if (l.joint == JointType::kFixed) continue;
      float q0 = l.lower < l.upper ? std::clamp(0.0f, l.lower, l.upper) : 0.0f;
      mb->setJointPos(i, q0);
      mb->setJointVel(i, 0);
    }
    mb->clearForcesAndTorques();
    mb->clearVelocities();
    mb->setCanSleep(ms.can_sleep);
    mb->wakeUp();
  }

  for (auto* m : w.motors)
    if (m) m->setVelocityTarget(0);
  std::fill(w.kin_target.begin(), w.kin_target.end(), 0.0f);
  std::fill(w.kin_qd.begin(), w.kin_qd.end(), 0.0f);
  std::fill(w.kin_push.begin(), w.kin_push.end(), 0.0f);
  for (size_t r = 0; r < w.rigids.size(); ++r) {
    const RigidBodySpec& rs = s.spec.bodies[r];
    set_body_pose(env, static_cast<int>(r), rs.pos, rs.quat);
  }
  sync_transforms(env);
}

void PhysicsWorlds::set_joint_position(int env, int joint, float q) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  for (size_t m = 0; m < w.mbs.size(); ++m) {
    int local = joint - s.mb_joint_offset[m];
    if (local >= 0 && local < w.mbs[m]->getNumLinks()) {
      w.mbs[m]->setJointPos(local, q);
      w.mbs[m]->setJointVel(local, 0);
      w.kin_qd[static_cast<size_t>(joint)] = 0;
      return;
    }
  }
  IGE_ASSERT(false, "joint index out of range");
}

void PhysicsWorlds::set_body_pose(int env, int r, const float pos[3], const float quat[4]) {
  EnvWorld& w = *impl_->envs[static_cast<size_t>(env)];
  btRigidBody* rb = w.rigids[static_cast<size_t>(r)].get();
  btTransform t(q4(quat), v3(pos));
  rb->setWorldTransform(t);
  rb->setInterpolationWorldTransform(t);
  if (rb->getMotionState()) rb->getMotionState()->setWorldTransform(t);
  rb->setLinearVelocity(btVector3(0, 0, 0));
  rb->setAngularVelocity(btVector3(0, 0, 0));
  rb->setInterpolationLinearVelocity(btVector3(0, 0, 0));
  rb->setInterpolationAngularVelocity(btVector3(0, 0, 0));
  rb->clearForces();
  rb->activate(true);
}

void PhysicsWorlds::Impl::place_kinematic(EnvWorld& w, size_t m, bool teleport) const {
  btMultiBody* mb = w.mbs[m].get();
  mb->forwardKinematics(w.scratch_q, w.scratch_m);
  const int first = mb_body_offset[m];
  for (int i = -1; i < mb->getNumLinks(); ++i) {
    btRigidBody* rb = w.kin_body[static_cast<size_t>(first + 1 + i)];
    if (!rb) continue;
    const btTransform& t =
        i < 0 ? mb->getBaseWorldTransform() : mb->getLink(i).m_cachedWorldTransform;
    rb->setWorldTransform(t);
    if (teleport) {
      rb->setInterpolationWorldTransform(t);
      rb->setLinearVelocity(btVector3(0, 0, 0));
      rb->setAngularVelocity(btVector3(0, 0, 0));
      rb->setInterpolationLinearVelocity(btVector3(0, 0, 0));
      rb->setInterpolationAngularVelocity(btVector3(0, 0, 0));
    }
  }
}

void PhysicsWorlds::sync_transforms(int env) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  for (size_t m = 0; m < w.mbs.size(); ++m) {
    if (s.spec.multibodies[m].kinematic) {
      s.place_kinematic(w, m, true);
      continue;
    }
    w.mbs[m]->forwardKinematics(w.scratch_q, w.scratch_m);
    w.mbs[m]->updateCollisionObjectWorldTransforms(w.scratch_q, w.scratch_m);
  }
  // Teleported bodies: stale contact points would push them on the first step.
  for (auto* o : w.body_objects)
    if (o && o->getBroadphaseHandle())
      w.world->getBroadphase()->getOverlappingPairCache()->cleanProxyFromPairs(
          o->getBroadphaseHandle(), w.dispatcher.get());
  w.world->updateAabbs();
}

void PhysicsWorlds::set_joint_velocity_target(int env, int joint, float v) {
  EnvWorld& w = *impl_->envs[static_cast<size_t>(env)];
  btMultiBodyJointMotor* m = w.motors[static_cast<size_t>(joint)];
  if (m) m->setVelocityTarget(v);
  w.kin_target[static_cast<size_t>(joint)] = v;  // read only for kinematic joints
}

void PhysicsWorlds::add_joint_force(int env, int joint, float f) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  for (size_t m = 0; m < w.mbs.size(); ++m) {
    int local = joint - s.mb_joint_offset[m];
    if (local >= 0 && local < w.mbs[m]->getNumLinks()) {
      if (!s.spec.multibodies[m].kinematic) w.mbs[m]->addJointTorque(local, f);
      return;
    }
  }
}

void PhysicsWorlds::set_body_linear_velocity(int env, int r, const float v[3]) {
  btRigidBody* rb = impl_->envs[static_cast<size_t>(env)]->rigids[static_cast<size_t>(r)].get();
  rb->activate(true);
  rb->setLinearVelocity(v3(v));
}

void PhysicsWorlds::body_linear_velocity(int env, int r, float out[3]) const {
  const btRigidBody* rb =
      impl_->envs[static_cast<size_t>(env)]->rigids[static_cast<size_t>(r)].get();
  const btVector3& v = rb->getLinearVelocity();
  out[0] = v.x();
  out[1] = v.y();
  out[2] = v.z();
}

void PhysicsWorlds::Impl::kinematic_prestep(EnvWorld& w) const {
  const float h = spec.dt;
  for (size_t m = 0; m < w.mbs.size(); ++m) {
    const MultiBodySpec& ms = spec.multibodies[m];
    if (!ms.kinematic) continue;
    btMultiBody* mb = w.mbs[m].get();
    bool moved = false;
    for (int i = 0; i < mb->getNumLinks(); ++i) {
      const LinkSpec& l = ms.links[static_cast<size_t>(i)];
      if (l.joint == JointType::kFixed) continue;
      const size_t slot = static_cast<size_t>(mb_joint_offset[m] + i);
      float v = w.kin_target[slot];
      if (l.max_velocity > 0) v = std::clamp(v, -l.max_velocity, l.max_velocity);
      // A force-limited gripper does not push on against more than its effort: it backs off,
      // faster the further the contact force is above the effort (against a kinematic pad a
      // squeezed object's penetration would otherwise keep growing the force).
      const float push = w.kin_push[slot];
      if (l.joint == JointType::kPrismatic && l.max_effort > 0 && v * push < 0 &&
          std::abs(push) > l.max_effort)
        v = -v * std::min(1.0f, (std::abs(push) - l.max_effort) / l.max_effort);
      const float q = static_cast<float>(mb->getJointPos(i));
      w.kin_prev[slot] = q;
      float qn = q + v * h;
      if (l.lower < l.upper) qn = std::clamp(qn, l.lower, l.upper);
      w.kin_qd[slot] = (qn - q) / h;
      if (qn != q) {
        mb->setJointPos(i, qn);
        moved = true;
      }
    }
    // Unmoved links keep their pose; Bullet then gives them zero velocity.
    if (moved) place_kinematic(w, m, false);
  }
  if (w.grasp_follow) {
    const btTransform& t = w.grasp_follow->getWorldTransform();
    btVector3 pivot = t * w.grasp_pivot_in_holder;
    if (w.grasp_rigid) {
      auto* c = static_cast<btMultiBodyFixedConstraint*>(w.grasp.get());
      c->setPivotInB(pivot);
      c->setFrameInB(t.getBasis() * w.grasp_frame_in_holder);
    } else {
      static_cast<btMultiBodyPoint2Point*>(w.grasp.get())->setPivotInB(pivot);
    }
  }
}

void PhysicsWorlds::Impl::kinematic_poststep(EnvWorld& w) const {
  // Bullet disables a rigid-body constraint whose row reached its breaking threshold, after
  // clamping the row there; re-enabling it keeps the clamp and drops the break (a grasp slips).
  if (w.grasp_typed && !w.grasp_typed->isEnabled()) w.grasp_typed->setEnabled(true);
  // A stopping link inside static geometry: the chain goes back to where it was (stalled).
  // The rigid body a kinematic link holds stalls its chain the same way: the held object is
  // pushed by an infinite-mass hand, so without this it would be crushed into what it meets
  // and squeezed out of the grasp, where a dynamic arm would stop against it.
  const btCollisionObject* held = w.grasp_typed ? &w.grasp_typed->getRigidBodyB() : nullptr;
  if (any_static_stop) {
    btDispatcher* d = w.world->getDispatcher();
    for (int i = 0; i < d->getNumManifolds(); ++i) {
      const btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
      const btCollisionObject* o0 = pm->getBody0();
      const btCollisionObject* o1 = pm->getBody1();
      const btCollisionObject* kin = o0->isKinematicObject() ? o0 : o1;
      if (held && !kin->isKinematicObject() && (o0 == held || o1 == held)) kin = held;
      const btCollisionObject* other = kin == o0 ? o1 : o0;
      const bool by_held = kin == held;
      // Static by its broadphase group (a fixed multibody base's collider has no static flag). A
      // dynamic body the link has pushed 4 mm deep into could not get out of the way (a door
      // against its stop): that stalls the arm too, as its motors would.
      const btBroadphaseProxy* oh = other->getBroadphaseHandle();
      if ((!kin->isKinematicObject() && !by_held) || !oh || other->isKinematicObject()) continue;
      const bool fixed = (oh->m_collisionFilterGroup & btBroadphaseProxy::StaticFilter) != 0;
      const btScalar limit = fixed ? -0.001 : -0.004;
      // Only a link moving further in stalls: one backing out of a contact goes free. A held
      // object moves with its holder.
      const btRigidBody* kb = by_held ? &w.grasp_typed->getRigidBodyA() : btRigidBody::upcast(kin);
      auto approaching = [&](const btManifoldPoint& cp) {
        const btVector3 p = kin == o0 ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB();
        const btVector3 v = kb->getVelocityInLocalPoint(p - kb->getCenterOfMassPosition());
        const btScalar vn = v.dot(cp.m_normalWorldOnB);  // B's normal points from B to A
        return kin == o0 ? vn < 0 : vn > 0;
      };
      bool in = false;
      for (int c = 0; c < pm->getNumContacts() && !in; ++c)
        in = approaching(pm->getContactPoint(c));
      if (!in) continue;
      bool deep = false;
      for (int c = 0; c < pm->getNumContacts() && !deep; ++c)
        deep = pm->getContactPoint(c).getDistance() < limit;
      // A jointed body pushed past its joint's limit (a door shoved against its stop, which an
      // infinite-mass link always wins) stalls the arm the same way.
      int om = 0, olink = 0;
      if (!deep && pm->getNumContacts() > 0 && !fixed && locate(other->getUserIndex(), om, olink) &&
          olink >= 0 && !spec.multibodies[static_cast<size_t>(om)].kinematic) {
        const LinkSpec& ol =
            spec.multibodies[static_cast<size_t>(om)].links[static_cast<size_t>(olink)];
        const float q = static_cast<float>(w.mbs[static_cast<size_t>(om)]->getJointPos(olink));
        deep = ol.lower < ol.upper && (q < ol.lower - 0.01f || q > ol.upper + 0.01f);
      }
      int m = 0, link = 0;
      if (!deep || !locate(kb->getUserIndex(), m, link)) continue;
      if (link < 0 || !spec.multibodies[static_cast<size_t>(m)]
                           .links[static_cast<size_t>(link)]
                           .stops_at_static)
        continue;
      btMultiBody* mb = w.mbs[static_cast<size_t>(m)].get();
      for (int j = 0; j < mb->getNumLinks(); ++j) {
        if (spec.multibodies[static_cast<size_t>(m)].links[static_cast<size_t>(j)].joint ==
            JointType::kFixed)
          continue;
        const size_t slot = static_cast<size_t>(mb_joint_offset[static_cast<size_t>(m)] + j);
        mb->setJointPos(j, w.kin_prev[slot]);
        w.kin_qd[slot] = 0;
      }
      place_kinematic(w, static_cast<size_t>(m), true);
    }
  }
  for (size_t j = 0; j < w.kin_push.size(); ++j) w.kin_push[j] = 0;
  btDispatcher* d = w.world->getDispatcher();
  const int n = d->getNumManifolds();
  for (int i = 0; i < n; ++i) {
    const btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
    if (pm->getNumContacts() == 0) continue;
    // A kinematic body touching a sleeping multibody: Bullet activates the link's collider but
    // not the btMultiBody, which is then not pushed (a sleeping button would not go down); wake
    // it, as a dynamic arm's common island would.
    const btCollisionObject* o0 = pm->getBody0();
    const btCollisionObject* o1 = pm->getBody1();
    if (o0->isKinematicObject() != o1->isKinematicObject()) {
      int m = 0, link = 0;
      const int other = (o0->isKinematicObject() ? o1 : o0)->getUserIndex();
      if (other >= 0 && locate(other, m, link) &&
          !spec.multibodies[static_cast<size_t>(m)].kinematic)
        w.mbs[static_cast<size_t>(m)]->wakeUp();
    }
    if (!any_gripper) continue;
    for (int side = 0; side < 2; ++side) {
      const btCollisionObject* o = side == 0 ? o0 : o1;
      const int body = o->getUserIndex();
      if (body < 0 || body >= bodies) continue;
      const int slot = gripper_slot[static_cast<size_t>(body)];
      if (slot < 0) continue;
      int m = 0, link = 0;
      locate(body, m, link);
      const LinkSpec& l = spec.multibodies[static_cast<size_t>(m)].links[static_cast<size_t>(link)];
      const btVector3 axis = o->getWorldTransform().getBasis() * v3(l.axis);
      // The normal points from body 1 to body 0: it pushes body 0 along it, body 1 against it.
      float f = 0;
      for (int c = 0; c < pm->getNumContacts(); ++c) {
        const btManifoldPoint& cp = pm->getContactPoint(c);
        f += cp.getAppliedImpulse() * cp.m_normalWorldOnB.dot(axis);
      }
      w.kin_push[static_cast<size_t>(slot)] += (side == 0 ? f : -f) / spec.dt;
    }
  }
}

namespace {
// Whether a's shape, its box `amin`-`amax` grown by `margin` already, comes within `margin` of
// b's, by their primitives' boxes: a compound is tested child by child, so an arm link inside a
// cabinet's box but clear of its walls is clear. Conservative (a box holds its primitive): false
// means no contact can start. b's whole box is its broadphase one (up to date: b is asleep or
// static, or its step has just ended).
bool near_boxes(const btCollisionObject& a, const btVector3& amin, const btVector3& amax,
                const btCollisionObject& b, btScalar margin) {
  const btBroadphaseProxy* h = b.getBroadphaseHandle();
  if (!TestAabbAgainstAabb2(amin, amax, h->m_aabbMin, h->m_aabbMax)) return false;
  const btCollisionShape* sa = a.getCollisionShape();
  const btCollisionShape* sb = b.getCollisionShape();
  const auto* ca = sa->isCompound() ? static_cast<const btCompoundShape*>(sa) : nullptr;
  const auto* cb = sb->isCompound() ? static_cast<const btCompoundShape*>(sb) : nullptr;
  if (!ca && !cb) return true;
  const btVector3 grow(margin, margin, margin);
  const int na = ca ? ca->getNumChildShapes() : 1, nb = cb ? cb->getNumChildShapes() : 1;
  for (int i = 0; i < na; ++i) {
    btVector3 imin = amin, imax = amax;
    if (ca) {
      ca->getChildShape(i)->getAabb(a.getWorldTransform() * ca->getChildTransform(i), imin, imax);
      imin -= grow;
      imax += grow;
      if (!TestAabbAgainstAabb2(imin, imax, h->m_aabbMin, h->m_aabbMax)) continue;
    }
    if (!cb) return true;
    for (int j = 0; j < nb; ++j) {
      btVector3 jmin, jmax;
      cb->getChildShape(j)->getAabb(b.getWorldTransform() * cb->getChildTransform(j), jmin, jmax);
      if (TestAabbAgainstAabb2(imin, imax, jmin, jmax)) return true;
    }
  }
  return false;
}
}  // namespace

// Nothing can happen in this step but the kinematic bodies moving: every dynamic body and
// multibody asleep, no grasp, and no kinematic link's primitive boxes (grown by a margin)
// overlapping a dynamic body's (near_boxes). A Bullet step would then only move the kinematic links
// and find no contact.
bool PhysicsWorlds::Impl::quiet(const EnvWorld& w) const {
  const btRigidBody* held = spec.skip_carry_steps ? rigid_held(w) : nullptr;
  if (w.grasp || (w.grasp_typed && !held)) return false;
  for (size_t m = 0; m < w.mbs.size(); ++m)
    if (!spec.multibodies[m].kinematic && w.mbs[m]->getNumLinks() > 0 && w.mbs[m]->isAwake())
      return false;
  for (const auto& r : w.rigids)
    if (r.get() != held && r->getInvMass() > 0 && r->getActivationState() != ISLAND_SLEEPING)
      return false;
  constexpr btScalar kMargin = 0.02;  // m: 20 steps at 1 m/s before a contact could start
  const btVector3 grow(kMargin, kMargin, kMargin);
  if (held) {
    // Carried: the held body must sit still in the grasp (it then moves as a part of its holder)
    // and be clear of everything but its holder's links, static bodies included.
    const btRigidBody& holder = w.grasp_typed->getRigidBodyA();
    if (!w.carry) {
      const btVector3 rel = held->getLinearVelocity() -
                            holder.getVelocityInLocalPoint(held->getCenterOfMassPosition() -
                                                           holder.getCenterOfMassPosition());
      if (rel.length2() > 1e-4 ||
          (held->getAngularVelocity() - holder.getAngularVelocity()).length2() > 1e-2)
        return false;
    }
    btVector3 hmin, hmax;
    held->getCollisionShape()->getAabb(held->getWorldTransform(), hmin, hmax);
    hmin -= grow;
    hmax += grow;
    for (const btCollisionObject* o : w.body_objects) {
      if (!o || o == held || o->isKinematicObject() || !o->getBroadphaseHandle()) continue;
      if (near_boxes(*held, hmin, hmax, *o, kMargin)) return false;
    }
  }
  for (const btRigidBody* k : w.kin_body) {
    if (!k) continue;
    btVector3 kmin, kmax;
    k->getCollisionShape()->getAabb(k->getWorldTransform(), kmin, kmax);
    kmin -= grow;
    kmax += grow;
    const bool stops =
        k->getBroadphaseHandle() &&
        (k->getBroadphaseHandle()->m_collisionFilterMask & btBroadphaseProxy::StaticFilter) != 0;
    for (const btCollisionObject* o : w.body_objects) {
      if (!o || o == held || o->isKinematicObject() || !o->getBroadphaseHandle()) continue;
      const bool fixed =
          (o->getBroadphaseHandle()->m_collisionFilterGroup & btBroadphaseProxy::StaticFilter) != 0;
      if (fixed && !stops) continue;
      if (near_boxes(*k, kmin, kmax, *o, kMargin)) return false;
    }
  }
  return true;
}

// The quiet step: the kinematic links are where prestep put them, with the one-step velocity
// Bullet would have given them; contacts of kinematic links are gone (none is within reach). A
// rigidly held body moves with its holder as if welded to it (the grasp's fixed constraint
// holds it there), at the holder's velocity; its contacts with the fingers stay as they were.
void PhysicsWorlds::Impl::quiet_step(EnvWorld& w) const {
  for (btRigidBody* k : w.kin_body)
    if (k) k->saveKinematicState(spec.dt);
  btRigidBody* held = spec.skip_carry_steps ? const_cast<btRigidBody*>(rigid_held(w)) : nullptr;
  if (!w.quiet || w.carry != (held != nullptr)) {
    // Entering: drop the manifolds of kinematic links from before, but the held body's.
    btDispatcher* d = w.world->getDispatcher();
    for (int i = d->getNumManifolds() - 1; i >= 0; --i) {
      btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
      if (held && (pm->getBody0() == held || pm->getBody1() == held)) continue;
      if (pm->getBody0()->isKinematicObject() || pm->getBody1()->isKinematicObject())
        pm->clearManifold();
    }
    if (held)
      w.carry_rel =
          w.grasp_typed->getRigidBodyA().getWorldTransform().inverse() * held->getWorldTransform();
  }
  if (held) {
    const btRigidBody& holder = w.grasp_typed->getRigidBodyA();
    const btTransform t = holder.getWorldTransform() * w.carry_rel;
    held->setWorldTransform(t);
    held->setInterpolationWorldTransform(t);
    held->setLinearVelocity(
        holder.getVelocityInLocalPoint(t.getOrigin() - holder.getCenterOfMassPosition()));
    held->setAngularVelocity(holder.getAngularVelocity());
    held->setInterpolationLinearVelocity(held->getLinearVelocity());
    held->setInterpolationAngularVelocity(held->getAngularVelocity());
  }
  for (auto& mb : w.mbs) mb->clearForcesAndTorques();  // forces given for this step lapse
  std::fill(w.kin_push.begin(), w.kin_push.end(), 0.0f);
  w.quiet = true;
  w.carry = held != nullptr;
  ++w.skipped;
}

void PhysicsWorlds::step(int env) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  if (s.any_kinematic) {
    s.kinematic_prestep(w);
    if (s.spec.skip_quiet_steps && s.quiet(w)) {
      s.quiet_step(w);
      return;
    }
  }
  w.quiet = false;
  w.carry = false;
  w.world->stepSimulation(s.spec.dt, 0, s.spec.dt);
  if (s.any_kinematic) {
    s.kinematic_poststep(w);
    // An infinite-mass link that wedges an object against the furniture makes the contact solver
    // push it out at any speed (seen: a rack thrown 100 m by a push). Nothing in a lab moves
    // faster than this; clamp what the solver gave.
    constexpr btScalar kMaxSpeed = 3.0, kMaxSpin = 30.0;
    for (auto& r : w.rigids) {
      if (r->getInvMass() == 0) continue;
      const btScalar v = r->getLinearVelocity().length(), a = r->getAngularVelocity().length();
      if (v > kMaxSpeed) r->setLinearVelocity(r->getLinearVelocity() * (kMaxSpeed / v));
      if (a > kMaxSpin) r->setAngularVelocity(r->getAngularVelocity() * (kMaxSpin / a));
    }
  }
}

uint64_t PhysicsWorlds::skipped_steps(int env) const {
  return impl_->envs[static_cast<size_t>(env)]->skipped;
}

void PhysicsWorlds::raw_step(int env, int steps) {
  btMultiBodyDynamicsWorld* world = impl_->envs[static_cast<size_t>(env)]->world.get();
  const float dt = impl_->spec.dt;
  for (int k = 0; k < steps; ++k) world->stepSimulation(dt, 0, dt);
}

void PhysicsWorlds::read_poses(int env, comp::Pose* out) const {
  const Impl& s = *impl_;
  const EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  auto put = [&](int body, const btTransform& com_frame) {
    // Link frame = COM frame shifted back by the COM offset (the shift has no rotation).
    btTransform t = com_frame * btTransform(btQuaternion::getIdentity(),
                                            -s.body_com[static_cast<size_t>(body)]);
    const btVector3& p = t.getOrigin();
    btQuaternion q = t.getRotation();
    comp::Pose& o = out[body];
    o.pos[0] = p.x();
    o.pos[1] = p.y();
    o.pos[2] = p.z();
    o.quat[0] = q.x();
    o.quat[1] = q.y();
    o.quat[2] = q.z();
    o.quat[3] = q.w();
  };
  for (size_t m = 0; m < w.mbs.size(); ++m) {
    const btMultiBody* mb = w.mbs[m].get();
    put(s.mb_body_offset[m], mb->getBaseWorldTransform());
    for (int i = 0; i < mb->getNumLinks(); ++i)
      put(s.mb_body_offset[m] + 1 + i, mb->getLink(i).m_cachedWorldTransform);
  }
  for (size_t r = 0; r < w.rigids.size(); ++r)
    put(s.rigid_body_offset + static_cast<int>(r), w.rigids[r]->getWorldTransform());
}

void PhysicsWorlds::read_joints(int env, comp::JointState* out) const {
  const Impl& s = *impl_;
  const EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  for (size_t m = 0; m < w.mbs.size(); ++m) {
    const btMultiBody* mb = w.mbs[m].get();
    for (int i = 0; i < mb->getNumLinks(); ++i) {
      comp::JointState& j = out[s.mb_joint_offset[m] + i];
      bool moving = mb->getLink(i).m_jointType == btMultibodyLink::eRevolute ||
                    mb->getLink(i).m_jointType == btMultibodyLink::ePrismatic;
      j.q = moving ? static_cast<float>(mb->getJointPos(i)) : 0.0f;
      const float qd = s.spec.multibodies[m].kinematic
                           ? w.kin_qd[static_cast<size_t>(s.mb_joint_offset[m] + i)]
                           : static_cast<float>(mb->getJointVel(i));
      j.qd = moving ? qd : 0.0f;
    }
  }
}

bool PhysicsWorlds::touching(int env, int a, int b) const {
  const EnvWorld& w = *impl_->envs[static_cast<size_t>(env)];
  btDispatcher* d = w.world->getDispatcher();
  const int n = d->getNumManifolds();
  for (int i = 0; i < n; ++i) {
    const btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
    int ia = pm->getBody0()->getUserIndex(), ib = pm->getBody1()->getUserIndex();
    if (!((ia == a && ib == b) || (ia == b && ib == a))) continue;
    for (int c = 0; c < pm->getNumContacts(); ++c)
      if (pm->getContactPoint(c).getDistance() <= 0.001f) return true;
  }
  return false;
}

float PhysicsWorlds::contact_force(int env, int body) const {
  const EnvWorld& w = *impl_->envs[static_cast<size_t>(env)];
  btDispatcher* d = w.world->getDispatcher();
  const int n = d->getNumManifolds();
  float impulse = 0;
  for (int i = 0; i < n; ++i) {
    const btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
    if (pm->getBody0()->getUserIndex() != body && pm->getBody1()->getUserIndex() != body) continue;
    for (int c = 0; c < pm->getNumContacts(); ++c)
      impulse += pm->getContactPoint(c).getAppliedImpulse();
  }
  return impulse / impl_->spec.dt;
}

bool PhysicsWorlds::attach(int env, int holder, int object, bool rigid, const float pivot[3],
                           float max_force) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  if (w.grasp || w.grasp_typed) return false;
  int ma = 0, la = 0;
  IGE_ASSERT(s.locate(holder, ma, la) && la >= 0, "a grasp holder is a multibody link");
  w.grasp_holder_mb = ma;
  btMultiBody* mba = w.mbs[static_cast<size_t>(ma)].get();
  const bool kinematic = s.spec.multibodies[static_cast<size_t>(ma)].kinematic;
  const btTransform ta = mba->getLink(la).m_cachedWorldTransform;
  const btVector3 p = v3(pivot);
  const btScalar max_impulse = max_force * s.spec.dt;
  std::unique_ptr<btMultiBodyConstraint> c;
  if (object >= s.rigid_body_offset) {
    btRigidBody* rb = w.rigids[static_cast<size_t>(object - s.rigid_body_offset)].get();
    rb->activate(true);
    const btTransform& tb = rb->getWorldTransform();
    if (kinematic) {
      // Rigid body and kinematic link: a rigid-body constraint (Bullet's multibody constraints
      // need a multibody); it is kept awake while held, as a dynamic holder's island would.
      btRigidBody* ra = w.kin_body[static_cast<size_t>(holder)];
      IGE_ASSERT(ra, "a kinematic grasp holder has a shape");
      std::unique_ptr<btTypedConstraint> tc;
      if (rigid) {
        btTransform at_pivot(btQuaternion::getIdentity(), p);
        tc = std::make_unique<btFixedConstraint>(*ra, *rb, ta.inverse() * at_pivot,
                                                 tb.inverse() * at_pivot);
      } else {
        tc = std::make_unique<btPoint2PointConstraint>(*ra, *rb, ta.invXform(p), tb.invXform(p));
      }
      tc->setBreakingImpulseThreshold(max_impulse);  // also clamps each row there
      rb->setActivationState(DISABLE_DEACTIVATION);
      w.world->addConstraint(tc.get(), false);
      if (rigid) {
        // The holder and the links touching the body now (the fingers) stop colliding with it
        // (grasp_near_callback), their contact points from before dropped.
        btDispatcher* d = w.world->getDispatcher();
        w.grasp_parts.push_back(rb);
        for (int i = 0; i < d->getNumManifolds(); ++i) {
          btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
          const btCollisionObject* o0 = pm->getBody0();
          const btCollisionObject* o1 = pm->getBody1();
          if (o0 != rb && o1 != rb) continue;
          const btCollisionObject* other = o0 == rb ? o1 : o0;
          int om = 0, ol = 0;
          if (other != ra &&
              !(other->isKinematicObject() && s.locate(other->getUserIndex(), om, ol) && om == ma &&
                touching(env, other->getUserIndex(), object)))
            continue;
          w.grasp_parts.push_back(const_cast<btCollisionObject*>(other));
          d->clearManifold(pm);
        }
        if (std::find(w.grasp_parts.begin(), w.grasp_parts.end(), ra) == w.grasp_parts.end())
          w.grasp_parts.push_back(ra);
        for (btCollisionObject* o : w.grasp_parts) o->setUserIndex3(kGraspPart);
      }
      w.grasp_typed = std::move(tc);
      w.grasp_body = object;
      w.grasp_rigid = rigid;
      return true;
    }
    if (rigid) {
      btMatrix3x3 frame_a = ta.getBasis().transpose() * tb.getBasis();
      c = std::make_unique<btMultiBodyFixedConstraint>(mba, la, rb, ta.invXform(p), tb.invXform(p),
                                                       frame_a, btMatrix3x3::getIdentity());
    } else {
      c = std::make_unique<btMultiBodyPoint2Point>(mba, la, rb, ta.invXform(p), tb.invXform(p));
    }
  } else {
    int mb_index = 0, lb = 0;
    IGE_ASSERT(s.locate(object, mb_index, lb) && lb >= 0, "a grasped multibody part is a link");
    btMultiBody* mbb = w.mbs[static_cast<size_t>(mb_index)].get();
    IGE_ASSERT(!s.spec.multibodies[static_cast<size_t>(mb_index)].kinematic,
               "a grasped multibody is dynamic");
    mbb->wakeUp();
    const btTransform tb = mbb->getLink(lb).m_cachedWorldTransform;
    if (kinematic) {
      // The object's link held to a world target that moves with the kinematic holder (a
      // kinematic rigid body cannot be the other side of a multibody constraint: the solver has
      // no solver body for it outside its contacts). It stays awake while held.
      w.grasp_follow = w.kin_body[static_cast<size_t>(holder)];
      IGE_ASSERT(w.grasp_follow, "a kinematic grasp holder has a shape");
      w.grasp_pivot_in_holder = ta.invXform(p);
      w.grasp_frame_in_holder = ta.getBasis().transpose();
      if (rigid)
        c = std::make_unique<btMultiBodyFixedConstraint>(mbb, lb, nullptr, tb.invXform(p), p,
                                                         tb.getBasis().transpose(),
                                                         btMatrix3x3::getIdentity());
      else
        c = std::make_unique<btMultiBodyPoint2Point>(mbb, lb, nullptr, tb.invXform(p), p);
      mbb->setCanSleep(false);
    } else if (rigid) {
      btMatrix3x3 frame_a = ta.getBasis().transpose() * tb.getBasis();
      c = std::make_unique<btMultiBodyFixedConstraint>(
          mba, la, mbb, lb, ta.invXform(p), tb.invXform(p), frame_a, btMatrix3x3::getIdentity());
    } else {
      c = std::make_unique<btMultiBodyPoint2Point>(mba, la, mbb, lb, ta.invXform(p),
                                                   tb.invXform(p));
    }
  }
  c->setMaxAppliedImpulse(max_impulse);
  w.world->addMultiBodyConstraint(c.get());
  w.grasp = std::move(c);
  w.grasp_body = object;
  w.grasp_rigid = rigid;
  return true;
}

void PhysicsWorlds::detach(int env) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  if (w.grasp_typed) {
    w.world->removeConstraint(w.grasp_typed.get());
    w.grasp_typed.reset();
    for (btCollisionObject* o : w.grasp_parts) o->setUserIndex3(-1);
    w.grasp_parts.clear();
    btRigidBody* rb = w.rigids[static_cast<size_t>(w.grasp_body - s.rigid_body_offset)].get();
    if (s.spec.bodies[static_cast<size_t>(w.grasp_body - s.rigid_body_offset)].can_sleep)
      rb->forceActivationState(ACTIVE_TAG);
  }
  if (w.grasp) {
    w.world->removeMultiBodyConstraint(w.grasp.get());
    w.grasp.reset();
    if (w.grasp_follow) {
      int m = 0, link = 0;
      s.locate(w.grasp_body, m, link);
      w.mbs[static_cast<size_t>(m)]->setCanSleep(
          s.spec.multibodies[static_cast<size_t>(m)].can_sleep);
    }
  }
  w.grasp_follow = nullptr;
  w.grasp_body = -1;
  w.grasp_holder_mb = -1;
}

int PhysicsWorlds::attached_body(int env) const {
  return impl_->envs[static_cast<size_t>(env)]->grasp_body;
}

float PhysicsWorlds::held_support_force(int env) const {
  const Impl& s = *impl_;
  const EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  if (w.grasp_body < 0) return 0;
  btDispatcher* d = w.world->getDispatcher();
  float up = 0;
  for (int i = 0; i < d->getNumManifolds(); ++i) {
    const btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
    const int b0 = pm->getBody0()->getUserIndex(), b1 = pm->getBody1()->getUserIndex();
    if (b0 != w.grasp_body && b1 != w.grasp_body) continue;
    int m = 0, link = 0;
    if (s.locate(b0 == w.grasp_body ? b1 : b0, m, link) && m == w.grasp_holder_mb) continue;
    // The normal points from body 1 to body 0: it pushes body 0 along it, body 1 against it.
    const float sign = b0 == w.grasp_body ? 1.0f : -1.0f;
    for (int c = 0; c < pm->getNumContacts(); ++c) {
      const btManifoldPoint& cp = pm->getContactPoint(c);
      up += sign * static_cast<float>(cp.getAppliedImpulse() * cp.m_normalWorldOnB.z());
    }
  }
  return up / s.spec.dt;
}

size_t PhysicsWorlds::bytes_per_env() const {
  // Bullet does not report its heap use; count the objects we allocate per world.
  const Impl& s = *impl_;
  const EnvWorld& w = *s.envs[0];
  size_t b = sizeof(EnvWorld) + sizeof(btMultiBodyDynamicsWorld) + sizeof(btDbvtBroadphase) +
             sizeof(btCollisionDispatcher) + sizeof(btDefaultCollisionConfiguration) +
             sizeof(btMultiBodyConstraintSolver);
  for (const auto& mb : w.mbs)
    b += sizeof(btMultiBody) + static_cast<size_t>(mb->getNumLinks()) * sizeof(btMultibodyLink);
  b += w.colliders.size() * sizeof(btMultiBodyLinkCollider);
  b += w.rigids.size() * (sizeof(btRigidBody) + sizeof(btDefaultMotionState));
  b += w.kin_store.size() * sizeof(btRigidBody);
  b += w.motor_store.size() * sizeof(btMultiBodyJointMotor);
  b += w.limits.size() * sizeof(btMultiBodyJointLimitConstraint);
  b += static_cast<size_t>(w.world->getDispatcher()->getNumManifolds()) *
       sizeof(btPersistentManifold);
  return b;
}

}  // namespace ige::physics
