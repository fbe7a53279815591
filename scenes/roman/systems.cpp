// The lab's systems and their order in the schedule: act, the decision's substep loop (control,
// the lab's forces, physics' apply grasps -> apply commands -> step -> write back, the button
// latch, perception) and the task's evaluate and observe. Each is a free function over the
// components it takes: its parameter list is its declaration (const: read, else written), and
// what it reaches through the context (the physics, the step outputs) is added by tag.
#include "scenes/roman/systems.hpp"

#include <algorithm>
#include <utility>

#include "engine/env_system.hpp"
#include "scenes/roman/controller.hpp"
#include "scenes/roman/perception.hpp"
#include "scenes/roman/skills.hpp"

namespace ige::roman {

using comp::CameraView;
using comp::GatingNoise;
using comp::Grasp;
using comp::HandState;
using comp::JointCommand;
using comp::JointState;
using comp::ObjectsOfInterest;
using comp::Perception;
using comp::Pose;
using comp::SkillState;
using comp::TaskProgress;
using physics::BulletState;
using Ctx = RomanEnv::Ctx;
namespace L = layout;

namespace {

// The button's spring: 300 N/m with a 5 mm preload pushes the cap back up.
constexpr float kButtonK = 300.0f, kButtonPreload = 0.005f, kButtonDamping = 1.0f;

// act: start the chosen skill (a new one lets go of what the last one held) or go on with it.
void act(Ctx& c, int, const Action& a, const Perception& per, const HandState& hand,
         const ObjectsOfInterest& oi, SkillState& s, Grasp& grasp) {
  // Selected again: go on where it was. A finished plan whose sub-task is still not done (skill
  // k does OI state k) starts afresh from what the camera sees now, as a robot tries a missed
  // press or a dropped vial again; a done one stays finished.
  const bool finished = s.phase >= s.num_phases;
  if (s.skill == a.value && !(finished && !oi_bit(oi, a.value))) {
    ++s.decisions;
    return;
  }
  const SkillBodies bodies{c.ids.drawer_body, c.ids.door_body, c.ids.cover_body, c.ids.vial_body,
                           c.ids.rack_body};
  // A carried object (not a handle) stays in the hand: the new plan puts it down.
  const int held = grasp.object;
  const int carried =
      held >= 0 && (held == bodies.cover || held == bodies.vial || held == bodies.rack) ? held : -1;
  if (carried < 0) comp::let_go(grasp);
  plan_skill(a.value, per, hand, bodies, s, carried);
  s.decisions = 1;
}

void control(Ctx& c, int env, std::span<const JointState> joints, const Perception& per,
             SkillState& s, HandState& hand, std::span<JointCommand> cmd, Grasp& grasp) {
  control_tick(c.lab, c.ids, c.phys, env, joints, per, s, hand, cmd, grasp);
}

// The lab's own forces: the button's spring, and the conveyor carrying what lies on its belt
// towards its end once the button was pressed.
void lab_forces(Ctx& c, int env, std::span<const JointState> joints, std::span<const Pose> poses,
                const ObjectsOfInterest& oi, const Grasp& grasp) {
  const JointState& bj = joints[static_cast<size_t>(c.ids.button_joint)];
  c.phys.add_joint_force(env, c.ids.button_joint,
                         -kButtonK * (bj.q + kButtonPreload) - kButtonDamping * bj.qd);
  if (!oi.button_pressed) return;
  for (int rb : {c.lab.rack_rb, c.lab.vial_rb}) {
    const int body = c.phys.rigid_body_index(rb);
    const float* p = poses[static_cast<size_t>(body)].pos;
    if (p[0] > L::kBelt[0] && p[0] < L::kBelt[1] - 0.05f && p[1] > L::kBelt[2] &&
        p[1] < L::kBelt[3] && p[2] < 0.1f && grasp.object != body) {
      float v[3];
      c.phys.body_linear_velocity(env, rb, v);
      v[0] = L::kBeltSpeed;
      c.phys.set_body_linear_velocity(env, rb, v);
    }
  }
}

// The button latches once the cap went past 80 % of its travel.
void button_latch(Ctx& c, int, std::span<const JointState> joints, ObjectsOfInterest& oi) {
  if (joints[static_cast<size_t>(c.ids.button_joint)].q >= 0.8f * L::kButtonTravel)
    oi.button_pressed = 1;
}

// Perception at its rate (10 Hz): measurements of what is visible, a camera frame every
// frame_every updates; the last update of a decision sees the state the decision ends in.
void perceive(Ctx& c, int env, std::span<const Pose> poses, std::span<const JointState> joints,
              const Grasp& grasp, Perception& per, CameraView& view, Pcg32& rng) {
  const bool frame = ++view.updates % static_cast<uint32_t>(c.cfg.frame_every) == 0;
  c.perceiver.update(env, frame, poses.data(), joints.data(), grasp.object, per, view, rng);
}

// The hand from the arm model and the finger contacts, the OI states from the true state, the
// reward and the episode's end.
void evaluate(Ctx& c, int env, std::span<const Pose> poses, std::span<const JointState> joints,
              const Grasp& grasp, HandState& hand, ObjectsOfInterest& oi, TaskProgress& tp) {
  Eigen::Vector3f x = tcp_position(c.lab, c.ids, joints);
  for (int i = 0; i < 3; ++i) hand.pos[i] = x[i];
  hand.start_distance = (x - Eigen::Vector3f(hand.start[0], hand.start[1], hand.start[2])).norm();
  hand.finger_force[0] = c.phys.contact_force(env, c.ids.finger_body[0]);
  hand.finger_force[1] = c.phys.contact_force(env, c.ids.finger_body[1]);
  compute_oi(c.ids, poses.data(), joints.data(), grasp.object, hand, oi);
  bool success = false;
  c.reward(env) = task_reward(oi, c.cfg.dense_reward, tp, success);
  c.terminated(env) = static_cast<uint8_t>(success);
}

}  // namespace

// The gating network's observation. Its object positions are where the camera last saw each object
// plus the robustness test's noise, drawn here, fresh at every decision, from the env's gating
// stream: nothing else reads that stream, so the skills never see it (nor it their noise).
void observe(Ctx& c, int env, const HandState& hand, const Perception& per,
             const ObjectsOfInterest& oi, GatingNoise& noise) {
  const float sigma = static_cast<float>(c.cfg.noise_cm * 0.01);
  auto o = c.obs_row(env);
  size_t k = 0;
  // --observation booleans: every continuous value is 0 and no gating noise is drawn.
  const bool full = c.cfg.continuous_observation;
  const auto value = [full](float x) { return full ? x : 0.0f; };
  for (int i = 0; i < 3; ++i) o[k++] = value(hand.pos[i]);
  for (int i = 0; i < 3; ++i) o[k++] = value(hand.vel[i]);
  for (int i = 0; i < 2; ++i) o[k++] = value(std::min(hand.finger_force[i] / 50.0f, 2.0f));
  for (int p : {kPDrawerHandle, kPBoxCover, kPDoorHandle, kPRack, kPVial, kPButton})
    for (int i = 0; i < 3; ++i)
      o[k++] = full ? per.seen[p][i] + sigma * static_cast<float>(noise.rng.normal()) : 0.0f;
  o[k++] = oi.button_pressed;
  o[k++] = value(hand.start_distance / 1.5f);
  for (int i = 0; i < kNumOi; ++i) o[k++] = oi_bit(oi, i);
  for (int p = 0; p < comp::kNumPerceived; ++p) o[k++] = per.visible[p];
}

void add_lab_systems(Ctx& c, World& world, Schedule& schedule) {
  const auto bullet = ids<BulletState>();
  schedule.add(env_system(world, "act", act, c));

  // Envs in different skills cost different amounts: balanced chunks.
  std::vector<SystemDesc> loop;
  // control reads the last step's contacts (touching, the support force).
  loop.push_back(env_system(world, "control", control, c,
                            {.reads = bullet, .balance = true, .every = c.cfg.control_every}));
  loop.push_back(
      env_system(world, "lab_forces", lab_forces, c, {.writes = bullet, .balance = true}));
  for (SystemDesc& s : physics::substep_systems(c.phys, world)) {
    s.balance = true;
    loop.push_back(std::move(s));
  }
  loop.push_back(env_system(world, "button_latch", button_latch, c, {.balance = true}));
  // The camera's own state (Embree's scene per env) is outside the World, read after the step.
  loop.push_back(env_system(world, "perceive", perceive, c,
                            {.reads = bullet,
                             .balance = true,
                             .every = c.cfg.perceive_every,
                             .offset = c.cfg.perceive_every - 1}));
  schedule.add_substeps("decision", c.cfg.decision_steps, std::move(loop));

  schedule.add(env_system(world, "evaluate", evaluate, c,
                          {.reads = bullet, .writes = ids<RewardBuffer, DoneBuffer>()}));
  schedule.add(env_system(world, "observe", observe, c, {.writes = ids<ObservationBuffer>()}));
}

}  // namespace ige::roman
