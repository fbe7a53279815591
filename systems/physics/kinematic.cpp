// The kinematic multibody (MultiBodySpec::kinematic, the fast arm model): its joints integrated
// from velocity commands within their limits and force-limited grippers, its links placed as
// kinematic bodies, and the stall logic (a link that meets static geometry, or a held body that
// does, undoes its chain's motion of that step).
#include <BulletDynamics/Featherstone/btMultiBodyPoint2Point.h>
#include <algorithm>

#include "systems/physics/world_impl.hpp"

namespace ige::physics {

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
  if (w.grasp_follow)
    static_cast<btMultiBodyPoint2Point*>(w.grasp.get())
        ->setPivotInB(w.grasp_follow->getWorldTransform() * w.grasp_pivot_in_holder);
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

}  // namespace ige::physics
