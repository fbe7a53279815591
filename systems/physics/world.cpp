// Building the per-env Bullet worlds from a WorldSpec, putting them back to their start, and
// their state in and out: poses, joint positions, motor targets, forces, velocities.
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <LinearMath/btQuickprof.h>
#include <algorithm>
#include <mutex>

#include "engine/error.hpp"
#include "systems/physics/world_impl.hpp"

namespace ige::physics {
namespace {

// Bullet's default profiler keeps global per-thread trees; a no-op hook keeps worlds stepped
// from many threads independent (and saves its cost).
void no_profile_enter(const char*) {}
void no_profile_leave() {}

// Bullet's shared library calls some of its inline math out of line, through the PLT, and the
// dynamic linker binds those calls to the executable's copies where it has them (ELF
// interposition): Bullet's dynamics and collision code then compute with these copies, compiled
// here with -march (FMA contractions), not with Bullet's own. ROMAN's recorded numbers were made
// with the executable supplying exactly these three (which copies a build emits otherwise depends
// on how the compiler inlines this library's own calls), so taking their addresses pins them:
// every build emits and exports them. Dropping one is a change of numbers (a scene revision).
[[gnu::used]] const auto bullet_matrix_product =
    static_cast<btMatrix3x3 (*)(const btMatrix3x3&, const btMatrix3x3&)>(&operator*);
[[gnu::used]] const auto bullet_transform_product =
    static_cast<btTransform (btTransform::*)(const btTransform&) const>(&btTransform::operator*);
[[gnu::used]] const auto bullet_transform_inverse = &btTransform::inverse;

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

btCollisionShape* PhysicsWorlds::Impl::make_compound(const std::vector<Primitive>& prims,
                                                     const float* com) {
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
