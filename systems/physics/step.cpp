// Stepping: one Bullet step of an env, and the quiet steps of a world with a kinematic
// multibody in which nothing dynamic is awake or within reach (no Bullet step is taken).
#include <algorithm>

#include "systems/physics/world_impl.hpp"

namespace ige::physics {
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
  if (w.grasp || w.grasp_typed) return false;
  for (size_t m = 0; m < w.mbs.size(); ++m)
    if (!spec.multibodies[m].kinematic && w.mbs[m]->getNumLinks() > 0 && w.mbs[m]->isAwake())
      return false;
  for (const auto& r : w.rigids)
    if (r->getInvMass() > 0 && r->getActivationState() != ISLAND_SLEEPING) return false;
  constexpr btScalar kMargin = 0.02;  // m: 20 steps at 1 m/s before a contact could start
  const btVector3 grow(kMargin, kMargin, kMargin);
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
      if (!o || o->isKinematicObject() || !o->getBroadphaseHandle()) continue;
      const bool fixed =
          (o->getBroadphaseHandle()->m_collisionFilterGroup & btBroadphaseProxy::StaticFilter) != 0;
      if (fixed && !stops) continue;
      if (near_boxes(*k, kmin, kmax, *o, kMargin)) return false;
    }
  }
  return true;
}

// The quiet step: the kinematic links are where prestep put them, with the one-step velocity
// Bullet would have given them; contacts of kinematic links are gone (none is within reach).
void PhysicsWorlds::Impl::quiet_step(EnvWorld& w) const {
  for (btRigidBody* k : w.kin_body)
    if (k) k->saveKinematicState(spec.dt);
  if (!w.quiet) {
    // Entering: drop the manifolds of kinematic links from before.
    btDispatcher* d = w.world->getDispatcher();
    for (int i = d->getNumManifolds() - 1; i >= 0; --i) {
      btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
      if (pm->getBody0()->isKinematicObject() || pm->getBody1()->isKinematicObject())
        pm->clearManifold();
    }
  }
  for (auto& mb : w.mbs) mb->clearForcesAndTorques();  // forces given for this step lapse
  std::fill(w.kin_push.begin(), w.kin_push.end(), 0.0f);
  w.quiet = true;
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

}  // namespace ige::physics
