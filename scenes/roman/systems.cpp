// The lab's systems and their order in the schedule: act, the decision's substep loop (control,
// the lab's forces, physics' apply -> step -> write back, the button latch, perception) and the
// task's evaluate and observe. Every system declares what it reads and writes (checked).
#include <utility>

#include "scenes/roman/controller.hpp"
#include "scenes/roman/perception.hpp"
#include "scenes/roman/roman_env.hpp"
#include "scenes/roman/skills.hpp"

namespace ige::roman {

using comp::CameraView;
using comp::GatingNoise;
using comp::HandState;
using comp::JointCommand;
using comp::JointState;
using comp::ObjectsOfInterest;
using comp::Perception;
using comp::Pose;
using comp::SkillState;
using comp::TaskProgress;
using physics::BulletState;
namespace L = layout;

namespace {
// The button's spring: 300 N/m with a 5 mm preload pushes the cap back up.
constexpr float kButtonK = 300.0f, kButtonPreload = 0.005f, kButtonDamping = 1.0f;
}  // namespace

void RomanEnv::add_systems() {
  // act: start the chosen skill (a new one lets go of what the last one held) or go on with it.
  schedule().add(SystemDesc{
      .name = "act",
      .reads = ids<ActionBuffer, Perception, HandState, ObjectsOfInterest>(),
      .writes = ids<SkillState, BulletState>(),
      .fn =
          [this](int b, int e) {
            const int32_t* act = actions().data();
            auto skills = world().column<SkillState>(robot_);
            const auto per = std::as_const(world()).column<Perception>(robot_);
            const auto hand = std::as_const(world()).column<HandState>(robot_);
            const auto oi = std::as_const(world()).column<ObjectsOfInterest>(robot_);
            const SkillBodies bodies{ids_.drawer_body, ids_.door_body, ids_.cover_body,
                                     ids_.vial_body, ids_.rack_body};
            for (int i = b; i < e; ++i) {
              const size_t u = static_cast<size_t>(i);
              SkillState& s = skills[u];
              // Selected again: go on where it was. A finished plan whose sub-task is still not
              // done (skill k does OI state k) starts afresh from what the camera sees now, as
              // a robot tries a missed press or a dropped vial again; a done one stays finished.
              const bool finished = s.phase >= s.num_phases;
              if (s.skill == act[i] && !(finished && !oi_bit(oi[u], act[i]))) {
                ++s.decisions;
                continue;
              }
              // A carried object (not a handle) stays in the hand: the new plan puts it down.
              const int held = phys_->attached_body(i);
              const int carried =
                  held >= 0 && (held == bodies.cover || held == bodies.vial || held == bodies.rack)
                      ? held
                      : -1;
              if (carried < 0) phys_->detach(i);
              plan_skill(act[i], per[u], hand[u], bodies, s, carried);
              s.decisions = 1;
            }
          },
      .grain = 1,
  });

  std::vector<SystemDesc> loop;
  loop.push_back(SystemDesc{
      .name = "control",
      .reads = ids<JointState, Perception>(),
      .writes = ids<SkillState, HandState, JointCommand, BulletState>(),
      .fn =
          [this](int i, int) {
            const size_t u = static_cast<size_t>(i);
            JointCommand* cmd = world().column<JointCommand>(pt_.joints).data() +
                                u * static_cast<size_t>(phys_->num_joints());
            control_tick(lab_, ids_, *phys_, i, joints(i),
                         std::as_const(world()).column<Perception>(robot_)[u],
                         world().column<SkillState>(robot_)[u],
                         world().column<HandState>(robot_)[u], cmd);
          },
      .grain = 1,
      .every = cfg_.control_every,
  });
  // The lab's own forces: the button's spring, and the conveyor carrying what lies on its belt
  // towards its end once the button was pressed.
  loop.push_back(SystemDesc{
      .name = "lab_forces",
      .reads = ids<JointState, Pose, ObjectsOfInterest>(),
      .writes = ids<BulletState>(),
      .fn =
          [this](int i, int) {
            const JointState& bj = joints(i)[ids_.button_joint];
            phys_->add_joint_force(i, ids_.button_joint,
                                   -kButtonK * (bj.q + kButtonPreload) - kButtonDamping * bj.qd);
            if (!std::as_const(world())
                     .column<ObjectsOfInterest>(robot_)[static_cast<size_t>(i)]
                     .button_pressed)
              return;
            const int held = phys_->attached_body(i);
            for (int rb : {lab_.rack_rb, lab_.vial_rb}) {
              const int body = phys_->rigid_body_index(rb);
              const float* p = poses(i)[body].pos;
              if (p[0] > L::kBelt[0] && p[0] < L::kBelt[1] - 0.05f && p[1] > L::kBelt[2] &&
                  p[1] < L::kBelt[3] && p[2] < 0.1f && held != body) {
                float v[3];
                phys_->body_linear_velocity(i, rb, v);
                v[0] = L::kBeltSpeed;
                phys_->set_body_linear_velocity(i, rb, v);
              }
            }
          },
      .grain = 1,
  });
  for (SystemDesc& s : physics::substep_systems(*phys_, world(), pt_)) loop.push_back(std::move(s));
  // The button latches once the cap went past 80 % of its travel.
  loop.push_back(SystemDesc{
      .name = "button_latch",
      .reads = ids<JointState>(),
      .writes = ids<ObjectsOfInterest>(),
      .fn =
          [this](int i, int) {
            if (joints(i)[ids_.button_joint].q >= 0.8f * L::kButtonTravel)
              world().column<ObjectsOfInterest>(robot_)[static_cast<size_t>(i)].button_pressed = 1;
          },
      .grain = 1,
  });
  // Perception at its rate (10 Hz): measurements of what is visible, a camera frame every
  // frame_every updates; the last update of a decision sees the state the decision ends in.
  loop.push_back(SystemDesc{
      .name = "perceive",
      .reads = ids<Pose, JointState, BulletState>(),
      .writes = ids<Perception, CameraView, Pcg32>(),
      .fn =
          [this](int i, int) {
            const size_t u = static_cast<size_t>(i);
            CameraView& view = world().column<CameraView>(robot_)[u];
            const bool frame = ++view.updates % static_cast<uint32_t>(cfg_.frame_every) == 0;
            perceiver_->update(i, frame, poses(i), joints(i), phys_->attached_body(i),
                               world().column<Perception>(robot_)[u], view, rngs()[u]);
          },
      .grain = 1,
      .every = cfg_.perceive_every,
      .offset = cfg_.perceive_every - 1,
  });
  for (SystemDesc& s : loop) s.balance = true;  // envs in different skills cost different amounts
  schedule().add_substeps("decision", cfg_.decision_steps, std::move(loop));

  schedule().add(SystemDesc{
      .name = "evaluate",
      .reads = ids<Pose, JointState, BulletState>(),
      .writes = ids<HandState, ObjectsOfInterest, TaskProgress, RewardBuffer, DoneBuffer>(),
      .fn =
          [this](int b, int e) {
            for (int i = b; i < e; ++i) evaluate(i);
          },
      .grain = 1,
  });
  schedule().add(SystemDesc{
      .name = "observe",
      .reads = ids<HandState, Perception, ObjectsOfInterest>(),
      .writes = ids<ObservationBuffer, GatingNoise>(),
      .fn =
          [this](int b, int e) {
            for (int i = b; i < e; ++i) observe(i);
          },
      .grain = 1,
  });
}

}  // namespace ige::roman
