// Contact queries over the last step's contact manifolds: whether two bodies touch, the normal
// force on a body, and the upward support of a held one.
#include "systems/physics/world_impl.hpp"

namespace ige::physics {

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

float PhysicsWorlds::support_force(int env, int body, int holder) const {
  const Impl& s = *impl_;
  const EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  if (body < 0) return 0;
  int holder_mb = -1, holder_link = 0;
  s.locate(holder, holder_mb, holder_link);
  btDispatcher* d = w.world->getDispatcher();
  float up = 0;
  for (int i = 0; i < d->getNumManifolds(); ++i) {
    const btPersistentManifold* pm = d->getManifoldByIndexInternal(i);
    const int b0 = pm->getBody0()->getUserIndex(), b1 = pm->getBody1()->getUserIndex();
    if (b0 != body && b1 != body) continue;
    int m = 0, link = 0;
    if (s.locate(b0 == body ? b1 : b0, m, link) && m == holder_mb) continue;
    // The normal points from body 1 to body 0: it pushes body 0 along it, body 1 against it.
    const float sign = b0 == body ? 1.0f : -1.0f;
    for (int c = 0; c < pm->getNumContacts(); ++c) {
      const btManifoldPoint& cp = pm->getContactPoint(c);
      up += sign * static_cast<float>(cp.getAppliedImpulse() * cp.m_normalWorldOnB.z());
    }
  }
  return up / s.spec.dt;
}

}  // namespace ige::physics
