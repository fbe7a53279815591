// Grasps: the constraint that ties a held object to its holder, made and dropped (the
// apply_grasps system calls these from the Grasp component, physics_systems.cpp).
#include <BulletDynamics/ConstraintSolver/btFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyPoint2Point.h>
#include <algorithm>

#include "engine/error.hpp"
#include "systems/physics/world_impl.hpp"

namespace ige::physics {

// While a kinematic link holds a rigid body rigidly, the fixed constraint alone carries it, as a
// welded grasp: contacts between the infinite-mass fingers and the held body would fight the
// constraint every step (the body jitters in the grasp, the constraint's rows hit their limit)
// and squeeze it out of the hand, where a dynamic gripper's fingers give way. The pairs of
// objects tagged kGraspPart (user index 3) are not collided.
void grasp_near_callback(btBroadphasePair& pair, btCollisionDispatcher& d,
                         const btDispatcherInfo& info) {
  const auto* a = static_cast<const btCollisionObject*>(pair.m_pProxy0->m_clientObject);
  const auto* b = static_cast<const btCollisionObject*>(pair.m_pProxy1->m_clientObject);
  if (a->getUserIndex3() == kGraspPart && b->getUserIndex3() == kGraspPart) return;
  btCollisionDispatcher::defaultNearCallback(pair, d, info);
}

// The grasps in use, one constraint each: a rigid body is welded to its holder (it keeps its
// orientation: a carried object), a link of a dynamic multibody is tied at the pivot and turns
// about it (a handle on a joint); the holder is a link of a kinematic or a dynamic multibody.
bool PhysicsWorlds::attach(int env, const comp::Grasp& g) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  if (w.grasp || w.grasp_typed) return false;
  const int holder = g.holder, object = g.object;
  int ma = 0, la = 0;
  IGE_ASSERT(s.locate(holder, ma, la) && la >= 0, "a grasp holder is a multibody link");
  btMultiBody* mba = w.mbs[static_cast<size_t>(ma)].get();
  const bool kinematic = s.spec.multibodies[static_cast<size_t>(ma)].kinematic;
  const btTransform ta = mba->getLink(la).m_cachedWorldTransform;
  const btVector3 p = v3(g.pivot);
  const btScalar max_impulse = g.max_force * s.spec.dt;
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
      btTransform at_pivot(btQuaternion::getIdentity(), p);
      auto tc = std::make_unique<btFixedConstraint>(*ra, *rb, ta.inverse() * at_pivot,
                                                    tb.inverse() * at_pivot);
      tc->setBreakingImpulseThreshold(max_impulse);  // also clamps each row there
      rb->setActivationState(DISABLE_DEACTIVATION);
      w.world->addConstraint(tc.get(), false);
      // The holder and the links touching the body now (the fingers) stop colliding with it
      // (grasp_near_callback), their contact points from before dropped; unless that is ablated
      // (WorldSpec::kinematic_grasp_collides: the pads go on touching it).
      if (!s.spec.kinematic_grasp_collides) {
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
      w.held = g;
      return true;
    }
    btMatrix3x3 frame_a = ta.getBasis().transpose() * tb.getBasis();
    c = std::make_unique<btMultiBodyFixedConstraint>(mba, la, rb, ta.invXform(p), tb.invXform(p),
                                                     frame_a, btMatrix3x3::getIdentity());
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
      c = std::make_unique<btMultiBodyPoint2Point>(mbb, lb, nullptr, tb.invXform(p), p);
      mbb->setCanSleep(false);
    } else {
      c = std::make_unique<btMultiBodyPoint2Point>(mba, la, mbb, lb, ta.invXform(p),
                                                   tb.invXform(p));
    }
  }
  c->setMaxAppliedImpulse(max_impulse);
  w.world->addMultiBodyConstraint(c.get());
  w.grasp = std::move(c);
  w.held = g;
  return true;
}

void PhysicsWorlds::detach(int env) {
  Impl& s = *impl_;
  EnvWorld& w = *s.envs[static_cast<size_t>(env)];
  const int body = w.held.object;
  if (w.grasp_typed) {
    w.world->removeConstraint(w.grasp_typed.get());
    w.grasp_typed.reset();
    for (btCollisionObject* o : w.grasp_parts) o->setUserIndex3(-1);
    w.grasp_parts.clear();
    btRigidBody* rb = w.rigids[static_cast<size_t>(body - s.rigid_body_offset)].get();
    if (s.spec.bodies[static_cast<size_t>(body - s.rigid_body_offset)].can_sleep)
      rb->forceActivationState(ACTIVE_TAG);
  }
  if (w.grasp) {
    w.world->removeMultiBodyConstraint(w.grasp.get());
    w.grasp.reset();
    if (w.grasp_follow) {
      int m = 0, link = 0;
      s.locate(body, m, link);
      w.mbs[static_cast<size_t>(m)]->setCanSleep(
          s.spec.multibodies[static_cast<size_t>(m)].can_sleep);
    }
  }
  w.grasp_follow = nullptr;
  w.held = comp::Grasp{};
}

const comp::Grasp& PhysicsWorlds::grasp(int env) const {
  return impl_->envs[static_cast<size_t>(env)]->held;
}

}  // namespace ige::physics
