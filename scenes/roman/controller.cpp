#include "scenes/roman/controller.hpp"

#include <algorithm>
#include <cmath>

#include "scenes/roman/skills.hpp"

namespace ige::roman {

using comp::PhaseKind;

namespace {
// Controller gains: position (1/s), orientation (1/s), DLS damping, null-space pull to "ready".
constexpr float kKp = 6.0f, kKr = 4.0f, kDamping2 = 0.0025f, kNullGain = 0.5f;
constexpr float kFingerSpeed = 0.1f;   // m/s
constexpr float kGraspForce = 150.0f;  // N the grasp constraint holds before it slips
constexpr float kTolerance = 0.006f;   // m, waypoint reached
constexpr float kBlockedN = 2.0f;      // N up on a held object: it rests on something
// Where a blocked placement tries next, relative to the plan (m): 4 mm steps round the goal,
// then 8 mm, the size of the error a grasp made from a poor estimate leaves in the hand.
constexpr float kSearch[comp::kMaxSearches][2] = {{0, 0.004f},  {0, -0.004f}, {0.004f, 0},
                                                  {-0.004f, 0}, {0, 0.008f},  {0, -0.008f},
                                                  {0.008f, 0},  {-0.008f, 0}};

// Phase `ph` moves a held object onto its place (the waypoint before a release, following the
// place's estimate) and a search is left.
bool can_search(const comp::SkillState& s, int ph) {
  return s.held && s.searches < comp::kMaxSearches && ph >= 1 && s.relative[ph] == 2 &&
         ph + 1 < s.num_phases && s.kind[ph + 1] == static_cast<uint8_t>(PhaseKind::kRelease);
}

// The placement (can_search) was pushed up short of its place: the object rests on something (a
// holder's rim). Lift 3 cm and lower it again at the next search offset.
void search_aside(comp::SkillState& s, int ph, float z_now) {
  const float* now = kSearch[s.searches];
  const float zero[2] = {0, 0};
  const float* before = s.searches > 0 ? kSearch[s.searches - 1] : zero;
  ++s.searches;
  for (int i = ph - 1; i < s.num_phases; ++i)
    if (s.relative[i] == 2)
      for (int a = 0; a < 2; ++a) s.target[i][a] += now[a] - before[a];
  s.target[ph - 1][2] = std::min(s.target[ph - 1][2], z_now + 0.03f);
  s.phase = ph - 1;
  s.ticks_in_phase = 0;
}

// Back to the approach of the grasp with the gripper open: a grasp that closed on nothing, or an
// object lost on the way. False when no retry is left (the plan goes on and fails physically).
bool retry(comp::SkillState& s, comp::Grasp& grasp) {
  if (s.retry_phase < 0 || s.retries >= comp::kMaxRetries) return false;
  comp::let_go(grasp);
  ++s.retries;
  s.held = 0;
  s.gripper_closed = 0;
  s.phase = s.retry_phase;
  s.ticks_in_phase = 0;
  return true;
}
}  // namespace

Eigen::Vector3f tcp_position(const Lab& lab, const LabIds& ids,
                             std::span<const comp::JointState> joints) {
  float q[7];
  for (int i = 0; i < 7; ++i) q[i] = joints[ids.arm_joint[i]].q;
  return lab.arm.tcp(q).translation();
}

void control_tick(const Lab& lab, const LabIds& ids, const physics::PhysicsWorlds& phys, int env,
                  std::span<const comp::JointState> js, const comp::Perception& per,
                  comp::SkillState& s, comp::HandState& hand, std::span<comp::JointCommand> cmd,
                  comp::Grasp& grasp) {
  float q[7], qd[7];
  for (int i = 0; i < 7; ++i) {
    q[i] = js[ids.arm_joint[i]].q;
    qd[i] = js[ids.arm_joint[i]].qd;
  }
  Eigen::Isometry3f tcp;
  Eigen::Matrix<float, 6, 7> jac;
  lab.arm.jacobian(q, tcp, jac);
  Eigen::Vector3f x = tcp.translation();
  Eigen::Vector3f v_now = jac.topRows<3>() * Eigen::Map<const Eigen::Matrix<float, 7, 1>>(qd);
  for (int i = 0; i < 3; ++i) {
    hand.pos[i] = x[i];
    hand.vel[i] = v_now[i];
  }

  // Waypoint logic.
  Eigen::Vector3f target(hand.start[0], hand.start[1], hand.start[2]);
  float yaw = 0, speed = 0.4f;
  if (s.skill >= 0 && s.num_phases > 0) {
    follow_estimate(per, hand.pos, s);
    const bool holding = grasp.object >= 0;
    // The object slipped out of the grasp (the grasp let go): start the grasp again.
    if (s.held && !holding && s.phase < s.num_phases &&
        s.kind[s.phase] != static_cast<uint8_t>(PhaseKind::kRelease))
      retry(s, grasp);
    int ph = std::min(s.phase, s.num_phases - 1);
    if (s.phase < s.num_phases) {
      ++s.ticks_in_phase;
      const float* t = s.target[ph];
      Eigen::Vector3f tp(t[0], t[1], t[2]);
      bool next = false;
      // Blocked (pressing the button home, a drawer at its stop, set down): 0.3 s still.
      const bool stalled = s.ticks_in_phase > 30 && v_now.norm() < 0.01f;
      switch (static_cast<PhaseKind>(s.kind[ph])) {
        case PhaseKind::kMove: {
          float d = (tp - x).norm();
          // Set down on something 8 mm or more above the place (a wrist sensor's reading of
          // several times the object's weight): not over the goal, try aside.
          // The contact scan only where a search could follow.
          if (can_search(s, ph) && x[2] - tp[2] > 0.008f &&
              phys.support_force(env, grasp.object, grasp.holder) > kBlockedN) {
            search_aside(s, ph, x[2]);
            break;
          }
          next = d < kTolerance || stalled || s.ticks_in_phase > 300;
          break;
        }
        case PhaseKind::kGrasp:
          s.gripper_closed = 1;
          if (!holding && s.grasp_object >= 0 &&
              phys.touching(env, ids.finger_body[0], s.grasp_object) &&
              phys.touching(env, ids.finger_body[1], s.grasp_object)) {
            float pivot[3] = {x[0], x[1], x[2]};
            comp::take_hold(grasp, ids.hand_body, s.grasp_object, pivot, kGraspForce);
            s.held = 1;
            s.ticks_in_phase = std::max(s.ticks_in_phase, 70);  // settle 0.1 s, then go on
          }
          // Closed on nothing after 0.8 s: open, back to the approach, grasp again.
          if (s.ticks_in_phase > 80 && !s.held && retry(s, grasp)) break;
          next = s.ticks_in_phase > 80;
          break;
        case PhaseKind::kSetDown: {
          // Rests on something (a wrist sensor's reading of several times its weight), the arm
          // stopped against it, or nothing held any more.
          next = !holding || phys.support_force(env, grasp.object, grasp.holder) > kBlockedN ||
                 stalled || s.ticks_in_phase > 300 || (tp - x).norm() < kTolerance;
          // Let go where the hand stopped, not at the set-down's floor.
          if (next && ph + 1 < s.num_phases)
            for (int a = 0; a < 3; ++a) s.target[ph + 1][a] = x[a];
          break;
        }
        case PhaseKind::kClose:
          s.gripper_closed = 1;
          next = true;
          break;
        case PhaseKind::kRelease:
          s.gripper_closed = 0;
          s.held = 0;
          comp::let_go(grasp);
          next = s.ticks_in_phase > 30;
          break;
      }
      if (next) {
        ++s.phase;
        s.ticks_in_phase = 0;
      }
    }
    ph = std::min(s.phase, s.num_phases - 1);
    target = Eigen::Vector3f(s.target[ph][0], s.target[ph][1], s.target[ph][2]);
    yaw = s.target[ph][3];
    speed = s.speed[ph];
  }

  // TCP twist towards the target, orientation held pointing down at the phase's yaw.
  Eigen::Matrix<float, 6, 1> twist;
  Eigen::Vector3f v = kKp * (target - x);
  float vn = v.norm();
  if (vn > speed) v *= speed / vn;
  Eigen::AngleAxisf aa(down_orientation(yaw) * tcp.linear().transpose());
  float ang = aa.angle();
  Eigen::Vector3f w = kKr * ang * aa.axis();
  if (w.norm() > 1.5f) w *= 1.5f / w.norm();
  twist.head<3>() = v;
  twist.tail<3>() = w;
  Eigen::Matrix<float, 6, 6> a = jac * jac.transpose();
  a.diagonal().array() += kDamping2;
  Eigen::Matrix<float, 6, 7> jpinv_t = a.ldlt().solve(jac);  // (J J^T + l^2)^-1 J
  Eigen::Matrix<float, 7, 1> dq = jpinv_t.transpose() * twist;
  Eigen::Matrix<float, 7, 1> rest;
  for (int i = 0; i < 7; ++i) rest(i) = kNullGain * (kArmReady[i] - q[i]);
  rest(6) = 0;  // the last joint sets the gripper's yaw; leave it to the task
  dq += rest - jpinv_t.transpose() * (jac * rest);
  float scale = 1.0f;
  for (int i = 0; i < 7; ++i) {
    const float lim = 0.8f * lab.arm.max_velocity[static_cast<size_t>(i)];
    if (std::abs(dq(i)) * scale > lim) scale = lim / std::abs(dq(i));
  }
  for (int i = 0; i < 7; ++i) cmd[ids.arm_joint[i]].velocity = dq(i) * scale;
  // Once the grasp holds the object the fingers stop where they are: squeezing on would push a
  // small object around inside the grasp (one pad harder than the other).
  const bool holding = s.held && grasp.object >= 0;
  const float fv = holding ? 0.0f : s.gripper_closed ? -kFingerSpeed : kFingerSpeed;
  cmd[ids.finger_joint[0]].velocity = fv;
  cmd[ids.finger_joint[1]].velocity = fv;
}

}  // namespace ige::roman
