#include "scenes/roman/roman_env.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "scenes/roman/skills.hpp"
#include "systems/physics/physics.hpp"
#ifdef IGE_ROMAN_VISION
#include "systems/vision/vision.hpp"
#endif

namespace ige::roman {

using comp::BodyHandle;
using comp::HandState;
using comp::JointCommand;
using comp::JointHandle;
using comp::JointState;
using comp::ObjectsOfInterest;
using comp::Perception;
using comp::PhaseKind;
using comp::Pose;
using comp::SkillState;
using comp::TaskProgress;
namespace L = layout;

const char* skill_name(int skill) {
  static const char* kNames[kNumSkills] = {"Pull",       "PickDrop", "RotateOpen", "PickPlace",
                                           "PickInsert", "Push",     "Button"};
  return skill >= 0 && skill < kNumSkills ? kNames[skill] : "none";
}

const char* oi_name(int k) {
  static const char* kNames[kNumOi] = {"drawer_open",   "cover_removed", "door_open",
                                       "rack_placed",   "vial_in_rack",  "rack_on_conveyor",
                                       "button_pressed"};
  return k >= 0 && k < kNumOi ? kNames[k] : "?";
}

namespace {

const uint8_t* oi_bits(const ObjectsOfInterest& oi) {
  return &oi.drawer_open;
}
uint8_t* oi_bits(ObjectsOfInterest& oi) {
  return &oi.drawer_open;
}

float dist_xy(const float* a, const float* b) {
  return std::hypot(a[0] - b[0], a[1] - b[1]);
}

// Controller gains: position (1/s), orientation (1/s), DLS damping, null-space pull to "ready".
constexpr float kKp = 6.0f, kKr = 4.0f, kDamping2 = 0.0025f, kNullGain = 0.5f;
constexpr float kFingerSpeed = 0.1f;   // m/s
constexpr float kGraspForce = 150.0f;  // N the grasp constraint holds before it slips
constexpr float kTolerance = 0.006f;   // m, waypoint reached
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

constexpr float kButtonK = 300.0f, kButtonPreload = 0.005f, kButtonDamping = 1.0f;

}  // namespace

int Config::max_episode_steps() const {
  double decisions = episode_s * physics_hz / decision_steps;
  return std::max(1, static_cast<int>(std::floor(decisions + 1e-9)));
}

std::string default_urdf_path() {
  return IGE_PANDA_URDF;
}

Config parse_config(const SceneArgs& args) {
  Config c;
  c.case_id = static_cast<int>(arg_int(args, "case", c.case_id, 1, 7));
  c.noise_cm = arg_double(args, "noise-cm", c.noise_cm, 0.0, 2.0);
  c.decision_steps = static_cast<int>(arg_int(args, "decision-steps", c.decision_steps, 1, 100000));
  c.physics_hz = static_cast<int>(arg_int(args, "physics-hz", c.physics_hz, 100, 10000));
  c.dense_reward = arg_bool(args, "dense-reward", c.dense_reward);
  c.episode_s = arg_double(args, "episode-s", c.episode_s, 0.001, 1e6);
  c.urdf = arg_string(args, "urdf", default_urdf_path());
  c.control_every = std::max(1, c.physics_hz / 100);
  for (const auto& [k, v] : args)
    if (k == "variant" || k == "size" || k == "randomize-actions" || k == "mapping-seed" ||
        k == "stochastic")
      throw UsageError("--" + k + " belongs to --scene deepsea, not roman");
  if (args.count("max-steps"))
    throw UsageError("--max-steps: roman's episode limit is --episode-s (simulated seconds)");
  return c;
}

int oracle_action(const ObjectsOfInterest& oi) {
  const uint8_t* bits = oi_bits(oi);
  for (int k = 0; k < kNumOi; ++k)
    if (!bits[k]) return k;
  return kButton;  // all done: Button's plan ends at home
}

// The scene's shapes for vision and render: every primitive of every body at the body's pose.
class RomanEnv::Geometry final : public SceneGeometry {
 public:
  explicit Geometry(const RomanEnv& env) : env_(env) {}
  void shapes(int env, std::vector<ShapeInstance>& out) const override {
    out.clear();
    const Lab& lab = env_.lab_;
    auto poses = env_.body_poses(env);
    for (size_t b = 0; b < lab.body_prims.size(); ++b) {
      const Pose& bp = poses[b];
      Eigen::Quaternionf bq(bp.quat[3], bp.quat[0], bp.quat[1], bp.quat[2]);
      Eigen::Vector3f bt(bp.pos[0], bp.pos[1], bp.pos[2]);
      for (size_t k = 0; k < lab.body_prims[b].size(); ++k) {
        const physics::Primitive& p = lab.body_prims[b][k];
        ShapeInstance s;
        s.kind = static_cast<ShapeInstance::Kind>(p.kind);
        s.object = lab.body_objects[b][k];
        s.category = category(s.object);
        s.dynamic = lab.body_dynamic[b] != 0;
        for (int i = 0; i < 3; ++i) s.size[i] = p.size[i];
        Eigen::Vector3f wp = bt + bq * Eigen::Vector3f(p.pos[0], p.pos[1], p.pos[2]);
        Eigen::Quaternionf wq = bq * Eigen::Quaternionf(p.quat[3], p.quat[0], p.quat[1], p.quat[2]);
        for (int i = 0; i < 3; ++i) s.pos[i] = wp[i];
        s.quat[0] = wq.x();
        s.quat[1] = wq.y();
        s.quat[2] = wq.z();
        s.quat[3] = wq.w();
        colour(s.object, s.rgb);
        out.push_back(s);
      }
    }
  }
  std::vector<std::string> object_names() const override {
    std::vector<std::string> n;
    for (int i = 0; i < kNumObjects; ++i) n.emplace_back(object_name(i));
    return n;
  }

 private:
  static ShapeInstance::Category category(uint16_t obj) {
    switch (obj) {
      case kObjRobot:
        return ShapeInstance::Category::kRobot;
      case kObjTable:
        return ShapeInstance::Category::kTable;
      case kObjVial:
      case kObjRack:
      case kObjDrawerHandle:
      case kObjBoxCover:
      case kObjDoorHandle:
      case kObjButton:
        return ShapeInstance::Category::kObjectOfInterest;
      case kObjConveyor:
        return ShapeInstance::Category::kGoal;
      default:
        return ShapeInstance::Category::kScenery;
    }
  }
  static void colour(uint16_t obj, float rgb[3]) {
    static const float kRgb[kNumObjects][3] = {
        {0.55f, 0.42f, 0.30f}, {0.92f, 0.92f, 0.95f}, {0.35f, 0.45f, 0.60f}, {0.85f, 0.70f, 0.20f},
        {0.60f, 0.35f, 0.20f}, {0.20f, 0.60f, 0.30f}, {0.30f, 0.70f, 0.95f}, {0.50f, 0.50f, 0.55f},
        {0.65f, 0.55f, 0.45f}, {0.90f, 0.60f, 0.10f}, {0.80f, 0.20f, 0.20f}, {0.15f, 0.15f, 0.15f},
        {0.95f, 0.10f, 0.10f}, {0.60f, 0.60f, 0.60f}};
    for (int i = 0; i < 3; ++i) rgb[i] = kRgb[obj][i];
  }
  const RomanEnv& env_;
};

RomanEnv::RomanEnv(const Config& config, int num_envs, Executor& exec)
    : BatchEnv(num_envs, exec, config.max_episode_steps()), cfg_(config) {
  if (cfg_.urdf.empty()) cfg_.urdf = default_urdf_path();
  lab_ = build_lab(physics::load_urdf(cfg_.urdf));
  lab_.spec.dt = 1.0f / static_cast<float>(cfg_.physics_hz);
  phys_ = std::make_unique<physics::PhysicsWorlds>(lab_.spec, num_envs);
  nb_ = phys_->num_bodies();
  nj_ = phys_->num_joints();
  for (int i = 0; i < 7; ++i)
    arm_joint_[i] = phys_->joint_index(lab_.panda, lab_.arm.joint_link[static_cast<size_t>(i)]);
  for (int i = 0; i < 2; ++i) {
    finger_joint_[i] = phys_->joint_index(lab_.panda, lab_.arm.finger_link[static_cast<size_t>(i)]);
    finger_body_[i] = phys_->body_index(lab_.panda, lab_.arm.finger_link[static_cast<size_t>(i)]);
  }
  hand_body_ = phys_->body_index(lab_.panda, lab_.arm.hand_link);
  drawer_joint_ = phys_->joint_index(lab_.drawer, 0);
  door_joint_ = phys_->joint_index(lab_.door, 0);
  button_joint_ = phys_->joint_index(lab_.button, 0);
  drawer_body_ = phys_->body_index(lab_.drawer, 0);
  door_body_ = phys_->body_index(lab_.door, 0);
  cover_body_ = phys_->rigid_body_index(lab_.cover_rb);
  vial_body_ = phys_->rigid_body_index(lab_.vial_rb);
  rack_body_ = phys_->rigid_body_index(lab_.rack_rb);

  bodies_ = world().create_table<Pose, BodyHandle>("bodies", nb_);
  joints_ = world().create_table<JointState, JointCommand, JointHandle>("joints", nj_);
  robot_ = world().create_table<HandState, SkillState, Perception, ObjectsOfInterest, TaskProgress>(
      "robot", 1);
  auto bh = world().column<BodyHandle>(bodies_);
  auto jh = world().column<JointHandle>(joints_);
  for (int e = 0; e < num_envs; ++e) {
    for (int b = 0; b < nb_; ++b) bh[static_cast<size_t>(e * nb_ + b)].index = b;
    for (int j = 0; j < nj_; ++j) jh[static_cast<size_t>(e * nj_ + j)].index = j;
  }
  const size_t n = static_cast<size_t>(num_envs);
  last_oi_.resize(n);
  last_per_.resize(n);
  last_skill_.assign(n, -1);
  steps_taken_.assign(n, 0);
  physics_seconds_.assign(n, 0.0);
  work_seconds_.assign(n, 0.0);
  geometry_ = std::make_unique<Geometry>(*this);
#ifdef IGE_ROMAN_VISION
  if (cfg_.use_vision) {
    // One camera per env over the workspace; the perceived point of each object is its grasp
    // point (handle bars, cover plate, vial, rack plate) or, for the button, the cap's top.
    vision::VisionConfig vc;
    vc.noise_cm = cfg_.noise_cm;
    vc.store_images = false;
    for (int p = 0; p < comp::kNumPerceived; ++p) vc.tracked.emplace_back(perceived_name(p));
    vc.anchors.push_back({"button", Eigen::Vector3f(0, 0, L::kButtonCapTop - 0.01f)});
    vision_ = std::make_unique<vision::VisionSystem>(*geometry_, num_envs, vc);
  }
#endif
  add_systems();

  std::vector<std::string> labels = {"hand_x",  "hand_y",  "hand_z",         "hand_vx",
                                     "hand_vy", "hand_vz", "finger_force_l", "finger_force_r"};
  for (const char* o : {"drawer_handle", "box_cover", "door_handle", "rack", "vial", "button"})
    for (const char* a : {"_x", "_y", "_z"}) labels.push_back(std::string(o) + a);
  labels.push_back("button_flag");
  labels.push_back("start_distance");
  for (int k = 0; k < kNumOi; ++k) labels.emplace_back(oi_name(k));
  for (int p = 0; p < comp::kNumPerceived; ++p)
    labels.push_back(std::string("visible_") + perceived_name(p));
  Space obs = Space::box({kObsDim}, -2.0f, 2.0f, labels);
  TaskInfo task;
  task.scene = "roman";
  task.variant = "case" + std::to_string(cfg_.case_id);
  std::vector<std::string> names;
  for (int k = 0; k < kNumSkills; ++k) names.emplace_back(skill_name(k));
  task.action_names = names;
  task.max_episode_steps = cfg_.max_episode_steps();
  task.goal =
      "You control a Franka Panda robot arm in a laboratory by choosing one of seven skills each "
      "second: Pull (pull the drawer open by its handle), PickDrop (pick the box cover and drop "
      "it at the unpack location), RotateOpen (open the cabinet door by its handle), PickPlace "
      "(take the rack out of the cabinet to the rack location), PickInsert (pick the vial and "
      "insert it into the rack), Push (push the rack onto the conveyor belt), Button (press the "
      "button that starts the conveyor, then return the hand to its start). The vial lies in a "
      "box with a cover, the box is inside the shut drawer, and the rack stands in a cabinet "
      "behind a closed door, so the order matters: the drawer must be open before the cover can "
      "be removed, the cover removed before the vial can be picked, the door open before the rack "
      "can be taken, the rack placed before the vial can be inserted, the vial in the rack before "
      "the rack is pushed onto the conveyor, and the rack on the conveyor before the button is "
      "pressed. Task case " +
      std::to_string(cfg_.case_id) +
      (cfg_.case_id == 7 ? " needs the whole sequence and the hand back at its start."
                         : " starts with the earlier sub-tasks already done.") +
      " Success (+1) comes only when the whole sequence is done; an episode lasts at most " +
      std::to_string(static_cast<int>(cfg_.episode_s)) + " s.";
  finalize(std::move(obs), Space::discrete(kNumSkills, names), std::move(task));
}

RomanEnv::~RomanEnv() {
  vision_.reset();  // it reads geometry_, which goes after it
}

const SceneGeometry* RomanEnv::geometry() const {
  return geometry_.get();
}

void RomanEnv::add_systems() {
  // act + simulate: start the chosen skill (or go on with it), then run its controller and the
  // physics for one decision; poses and joint states are written back after every physics step.
  schedule().add(SystemDesc{
      .name = "skills_physics",
      .reads = ids<ActionBuffer, Perception>(),
      .writes = ids<SkillState, HandState, Pose, JointState, JointCommand, ObjectsOfInterest>(),
      .fn =
          [this](int b, int e) {
            const int32_t* act = actions().data();
            for (int i = b; i < e; ++i) {
              auto t0 = std::chrono::steady_clock::now();
              start_skill(i, act[i]);
              simulate(i);
              if (time_physics_) work_seconds_[static_cast<size_t>(i)] += seconds_since(t0);
            }
          },
      .grain = 1,
  });
  // perceive: which objects are visible and where they seem to be (noise from the env's RNG).
  schedule().add(SystemDesc{
      .name = "perceive",
      .reads = ids<Pose, JointState>(),
      .writes = ids<Perception, Pcg32>(),
      .fn =
          [this](int b, int e) {
            Pcg32* rng = rngs().data();
            for (int i = b; i < e; ++i) {
              auto t0 = std::chrono::steady_clock::now();
              perceive(i, rng[i]);
              if (time_physics_) work_seconds_[static_cast<size_t>(i)] += seconds_since(t0);
            }
          },
      .grain = 1,
  });
  // evaluate: OI states from the physics, reward and termination, then the observation row.
  schedule().add(SystemDesc{
      .name = "evaluate",
      .reads = ids<Pose, JointState, HandState>(),
      .writes = ids<ObjectsOfInterest, TaskProgress, RewardBuffer, DoneBuffer, ObservationBuffer>(),
      .fn =
          [this](int b, int e) {
            for (int i = b; i < e; ++i) {
              auto t0 = std::chrono::steady_clock::now();
              evaluate(i);
              observe(i);
              if (time_physics_) work_seconds_[static_cast<size_t>(i)] += seconds_since(t0);
            }
          },
      .grain = 1,
  });
}

void RomanEnv::start_skill(int env, int skill) {
  SkillState& s = world().column<SkillState>(robot_)[static_cast<size_t>(env)];
  if (s.skill == skill) {  // selected again: go on where it was
    ++s.decisions;
    return;
  }
  phys_->detach(env);  // a new skill starts with an empty hand
  SkillBodies bodies{drawer_body_, door_body_, cover_body_, vial_body_, rack_body_};
  const Perception& per = world().column<Perception>(robot_)[static_cast<size_t>(env)];
  const HandState& hand = world().column<HandState>(robot_)[static_cast<size_t>(env)];
  plan_skill(skill, per, hand, bodies, s);
  s.decisions = 1;
}

void RomanEnv::simulate(int env) {
  const size_t u = static_cast<size_t>(env);
  ObjectsOfInterest& oi = world().column<ObjectsOfInterest>(robot_)[u];
  Pose* poses = world().column<Pose>(bodies_).data() + u * static_cast<size_t>(nb_);
  JointState* js = world().column<JointState>(joints_).data() + u * static_cast<size_t>(nj_);
  const int ce = cfg_.control_every;
  const int rack_rb = lab_.rack_rb, vial_rb = lab_.vial_rb;
  for (int k = 0; k < cfg_.decision_steps; ++k) {
    if (k % ce == 0) control(env);
    // The button's spring (and preload) pushes the cap back up.
    const JointState& bj = js[button_joint_];
    phys_->add_joint_force(env, button_joint_,
                           -kButtonK * (bj.q + kButtonPreload) - kButtonDamping * bj.qd);
    // The conveyor, once running, carries what lies on its belt towards its end.
    if (oi.button_pressed) {
      for (int rb : {rack_rb, vial_rb}) {
        int body = phys_->rigid_body_index(rb);
        const float* p = poses[body].pos;
        if (p[0] > L::kBelt[0] && p[0] < L::kBelt[1] - 0.05f && p[1] > L::kBelt[2] &&
            p[1] < L::kBelt[3] && p[2] < 0.1f && phys_->attached_body(env) != body) {
          float v[3];
          phys_->body_linear_velocity(env, rb, v);
          v[0] = L::kBeltSpeed;
          phys_->set_body_linear_velocity(env, rb, v);
        }
      }
    }
    if (time_physics_) {
      auto t0 = std::chrono::steady_clock::now();
      phys_->step(env);
      physics_seconds_[u] += seconds_since(t0);
    } else {
      phys_->step(env);
    }
    read_back(env);
    if (js[button_joint_].q >= 0.8f * L::kButtonTravel) oi.button_pressed = 1;
  }
  steps_taken_[u] += static_cast<uint64_t>(cfg_.decision_steps);
}

void RomanEnv::read_back(int env) {
  const size_t u = static_cast<size_t>(env);
  phys_->read_poses(env, world().column<Pose>(bodies_).data() + u * static_cast<size_t>(nb_));
  phys_->read_joints(env,
                     world().column<JointState>(joints_).data() + u * static_cast<size_t>(nj_));
}

// One controller update: the waypoint logic of the running skill, then the arm's joint velocity
// command from damped least squares on the TCP velocity, and the gripper.
void RomanEnv::control(int env) {
  const size_t u = static_cast<size_t>(env);
  SkillState& s = world().column<SkillState>(robot_)[u];
  HandState& hand = world().column<HandState>(robot_)[u];
  const JointState* js = world().column<JointState>(joints_).data() + u * static_cast<size_t>(nj_);
  float q[7], qd[7];
  for (int i = 0; i < 7; ++i) {
    q[i] = js[arm_joint_[i]].q;
    qd[i] = js[arm_joint_[i]].qd;
  }
  Eigen::Isometry3f tcp;
  Eigen::Matrix<float, 6, 7> jac;
  lab_.arm.jacobian(q, tcp, jac);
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
    int ph = std::min(s.phase, s.num_phases - 1);
    if (s.phase < s.num_phases) {
      ++s.ticks_in_phase;
      const float* t = s.target[ph];
      Eigen::Vector3f tp(t[0], t[1], t[2]);
      bool next = false;
      switch (static_cast<PhaseKind>(s.kind[ph])) {
        case PhaseKind::kMove: {
          float d = (tp - x).norm();
          // Blocked (pressing the button home, a drawer at its stop): give up after 0.3 s still.
          bool stalled = s.ticks_in_phase > 30 && v_now.norm() < 0.01f;
          next = d < kTolerance || stalled || s.ticks_in_phase > 300;
          break;
        }
        case PhaseKind::kGrasp:
          s.gripper_closed = 1;
          if (phys_->attached_body(env) < 0 && s.grasp_object >= 0 &&
              phys_->touching(env, finger_body_[0], s.grasp_object) &&
              phys_->touching(env, finger_body_[1], s.grasp_object)) {
            float pivot[3] = {x[0], x[1], x[2]};
            phys_->attach(env, hand_body_, s.grasp_object, s.grasp_rigid != 0, pivot, kGraspForce);
            s.ticks_in_phase = std::max(s.ticks_in_phase, 70);  // settle 0.1 s, then go on
          }
          next = s.ticks_in_phase > 80;
          break;
        case PhaseKind::kRelease:
          s.gripper_closed = 0;
          phys_->detach(env);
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
    const float lim = 0.8f * lab_.arm.max_velocity[static_cast<size_t>(i)];
    if (std::abs(dq(i)) * scale > lim) scale = lim / std::abs(dq(i));
  }
  for (int i = 0; i < 7; ++i) phys_->set_joint_velocity_target(env, arm_joint_[i], dq(i) * scale);
  const float fv = s.gripper_closed ? -kFingerSpeed : kFingerSpeed;
  phys_->set_joint_velocity_target(env, finger_joint_[0], fv);
  phys_->set_joint_velocity_target(env, finger_joint_[1], fv);
}

void RomanEnv::true_positions(int env, float out[comp::kNumPerceived][3]) const {
  auto poses = body_poses(env);
  auto put = [&](int p, const Pose& pose, const Eigen::Vector3f& local) {
    Eigen::Quaternionf q(pose.quat[3], pose.quat[0], pose.quat[1], pose.quat[2]);
    Eigen::Vector3f w = Eigen::Vector3f(pose.pos[0], pose.pos[1], pose.pos[2]) + q * local;
    for (int i = 0; i < 3; ++i) out[p][i] = w[i];
  };
  put(kPVial, poses[static_cast<size_t>(vial_body_)], Eigen::Vector3f::Zero());
  put(kPRack, poses[static_cast<size_t>(rack_body_)], Eigen::Vector3f::Zero());
  put(kPDrawerHandle, poses[static_cast<size_t>(drawer_body_)],
      Eigen::Vector3f(L::kDrawerHandleLocal[0], L::kDrawerHandleLocal[1],
                      L::kDrawerHandleLocal[2]));
  put(kPBoxCover, poses[static_cast<size_t>(cover_body_)], Eigen::Vector3f::Zero());
  put(kPDoorHandle, poses[static_cast<size_t>(door_body_)],
      Eigen::Vector3f(L::kDoorHandleLocal[0], L::kDoorHandleLocal[1], L::kDoorHandleLocal[2]));
  put(kPButton, poses[static_cast<size_t>(phys_->body_index(lab_.button, 0))],
      Eigen::Vector3f(0, 0, L::kButtonCapTop));
}

// Ground-truth visibility (the seam the ray-cast vision replaces): the box, and what is in it,
// cannot be seen while inside the chest; the vial not while the cover lies on the box; the rack
// not while it is in the cabinet with the door less than half open.
void RomanEnv::true_visibility(int env, uint8_t out[comp::kNumPerceived]) const {
  float p[comp::kNumPerceived][3];
  true_positions(env, p);
  const float* cover = p[kPBoxCover];
  const float* vial = p[kPVial];
  const float* rack = p[kPRack];
  const bool cover_out = cover[1] + 0.5f * L::kCoverHalf < L::kChestFrontY || cover[2] < 0.05f;
  const bool covered = dist_xy(cover, vial) < L::kCoverHalf && cover[2] > vial[2];
  const bool vial_in_chest = vial[1] > L::kChestFrontY - 0.02f && vial[0] > 0.38f &&
                             vial[0] < 0.62f && vial[2] < L::kChestTop;
  const bool rack_in_cabinet = rack[0] > L::kCabinetX[0] && rack[0] < L::kCabinetX[1] &&
                               rack[1] > L::kCabinetY[0] && rack[1] < L::kCabinetY[1];
  out[kPVial] = !covered && !vial_in_chest;
  out[kPRack] = !rack_in_cabinet || door_q(env) > 0.5f * L::kDoorOpen;
  out[kPDrawerHandle] = 1;
  out[kPBoxCover] = cover_out;
  out[kPDoorHandle] = 1;
  out[kPButton] = 1;
}

void RomanEnv::perceive(int env, Pcg32& rng) {
  Perception& per = world().column<Perception>(robot_)[static_cast<size_t>(env)];
#ifdef IGE_ROMAN_VISION
  if (vision_) {
    vision_->update_env(env, rng);
    for (int o = 0; o < comp::kNumPerceived; ++o) {
      const int obj = kPerceivedObject[o];
      per.visible[o] = vision_->visible(env, obj) ? 1 : 0;
      if (!per.visible[o]) continue;  // unseen: keep the last estimate
      Eigen::Vector3f v = vision_->perceived_position(env, obj);
      for (int i = 0; i < 3; ++i) per.pos[o][i] = v[i];
    }
    return;
  }
#endif
  float p[comp::kNumPerceived][3];
  true_positions(env, p);
  true_visibility(env, per.visible);
  const double sigma = cfg_.noise_cm * 0.01;
  for (int o = 0; o < comp::kNumPerceived; ++o) {
    if (!per.visible[o]) continue;  // unseen: keep the last estimate
    for (int i = 0; i < 3; ++i)
      per.pos[o][i] = p[o][i] + static_cast<float>(sigma > 0 ? sigma * rng.normal() : 0.0);
  }
}

float RomanEnv::drawer_q(int env) const {
  return const_cast<World&>(world())
      .column<JointState>(joints_)[static_cast<size_t>(env * nj_ + drawer_joint_)]
      .q;
}
float RomanEnv::door_q(int env) const {
  return const_cast<World&>(world())
      .column<JointState>(joints_)[static_cast<size_t>(env * nj_ + door_joint_)]
      .q;
}
float RomanEnv::button_q(int env) const {
  return const_cast<World&>(world())
      .column<JointState>(joints_)[static_cast<size_t>(env * nj_ + button_joint_)]
      .q;
}

std::span<const Pose> RomanEnv::body_poses(int env) const {
  auto all = const_cast<World&>(world()).column<Pose>(bodies_);
  return std::span<const Pose>(all.data() + static_cast<size_t>(env) * static_cast<size_t>(nb_),
                               static_cast<size_t>(nb_));
}

void RomanEnv::compute_oi(int env, ObjectsOfInterest& oi) const {
  auto poses = body_poses(env);
  const float* cover = poses[static_cast<size_t>(cover_body_)].pos;
  const float* vial = poses[static_cast<size_t>(vial_body_)].pos;
  const Pose& rp = poses[static_cast<size_t>(rack_body_)];
  const float* rack = rp.pos;
  const int held = phys_->attached_body(env);
  const float dq = drawer_q(env);
  const float box[2] = {L::kDrawerOrigin[0] + L::kBoxLocal[0],
                        L::kDrawerOrigin[1] + L::kBoxLocal[1] - dq};
  oi.drawer_open = dq >= 0.95f * L::kDrawerTravel;
  oi.cover_removed = dist_xy(cover, box) > 0.1f && cover[2] < 0.05f && held != cover_body_;
  oi.door_open = door_q(env) >= 0.85f * L::kDoorOpen;
  const bool on_belt = rack[0] > L::kBelt[0] + 0.01f && rack[0] < L::kBelt[1] - 0.01f &&
                       rack[1] > L::kBelt[2] + 0.01f && rack[1] < L::kBelt[3] - 0.01f &&
                       rack[2] < 0.03f;
  oi.rack_on_conveyor = on_belt && held != rack_body_;
  // Placed: at the rack location, or further along the push line towards and onto the belt.
  const bool on_push_line = std::abs(rack[1] - L::kRackLocation[1]) < 0.04f &&
                            rack[0] > L::kRackLocation[0] - 0.04f && rack[0] < L::kBelt[1];
  oi.rack_placed = held != rack_body_ && rack[2] < 0.03f &&
                   (dist_xy(rack, L::kRackLocation) < 0.04f || on_push_line || on_belt);
  Eigen::Quaternionf rq(rp.quat[3], rp.quat[0], rp.quat[1], rp.quat[2]);
  Eigen::Vector3f hole = Eigen::Vector3f(rack[0], rack[1], rack[2]) +
                         rq * Eigen::Vector3f(L::kRackHole[0], L::kRackHole[1], 0);
  oi.vial_in_rack = held != vial_body_ &&
                    std::hypot(vial[0] - hole[0], vial[1] - hole[1]) < 0.012f &&
                    vial[2] < rack[2] + 0.06f && vial[2] > rack[2];
  const HandState& hand =
      const_cast<World&>(world()).column<HandState>(robot_)[static_cast<size_t>(env)];
  oi.home = hand.start_distance < 0.05f;
}

void RomanEnv::evaluate(int env) {
  const size_t u = static_cast<size_t>(env);
  ObjectsOfInterest& oi = world().column<ObjectsOfInterest>(robot_)[u];
  TaskProgress& tp = world().column<TaskProgress>(robot_)[u];
  HandState& hand = world().column<HandState>(robot_)[u];
  // Hand values for the observation (the TCP from the arm's joints).
  const JointState* js = world().column<JointState>(joints_).data() + u * static_cast<size_t>(nj_);
  float q[7];
  for (int i = 0; i < 7; ++i) q[i] = js[arm_joint_[i]].q;
  Eigen::Vector3f x = lab_.arm.tcp(q).translation();
  for (int i = 0; i < 3; ++i) hand.pos[i] = x[i];
  hand.start_distance = std::sqrt((x[0] - hand.start[0]) * (x[0] - hand.start[0]) +
                                  (x[1] - hand.start[1]) * (x[1] - hand.start[1]) +
                                  (x[2] - hand.start[2]) * (x[2] - hand.start[2]));
  hand.finger_force[0] = phys_->contact_force(env, finger_body_[0]);
  hand.finger_force[1] = phys_->contact_force(env, finger_body_[1]);
  compute_oi(env, oi);
  const uint8_t* bits = oi_bits(oi);
  int done = 0;
  for (int k = 0; k < kNumOi; ++k) done += bits[k];
  const bool success = done == kNumOi && (cfg_.case_id != 7 || oi.home);
  float r = success ? 1.0f : 0.0f;
  if (cfg_.dense_reward) r += 0.1f * (static_cast<float>(done) - tp.progress);
  tp.progress = static_cast<float>(done);
  tp.success = success;
  reward_buffer()[u] = r;
  terminated_buffer()[u] = static_cast<uint8_t>(success);
}

void RomanEnv::observe(int env) {
  const size_t u = static_cast<size_t>(env);
  const HandState& hand = world().column<HandState>(robot_)[u];
  const Perception& per = world().column<Perception>(robot_)[u];
  const ObjectsOfInterest& oi = world().column<ObjectsOfInterest>(robot_)[u];
  auto o = obs_row(env);
  size_t k = 0;
  for (int i = 0; i < 3; ++i) o[k++] = hand.pos[i];
  for (int i = 0; i < 3; ++i) o[k++] = hand.vel[i];
  for (int i = 0; i < 2; ++i) o[k++] = std::min(hand.finger_force[i] / 50.0f, 2.0f);
  for (int p : {kPDrawerHandle, kPBoxCover, kPDoorHandle, kPRack, kPVial, kPButton})
    for (int i = 0; i < 3; ++i) o[k++] = per.pos[p][i];
  o[k++] = oi.button_pressed;
  o[k++] = hand.start_distance / 1.5f;
  const uint8_t* bits = oi_bits(oi);
  for (int i = 0; i < kNumOi; ++i) o[k++] = bits[i];
  for (int p = 0; p < comp::kNumPerceived; ++p) o[k++] = per.visible[p];
}

void RomanEnv::reset_env(int env, Pcg32& rng) {
  const size_t u = static_cast<size_t>(env);
  last_oi_[u] = world().column<ObjectsOfInterest>(robot_)[u];
  last_per_[u] = world().column<Perception>(robot_)[u];
  last_skill_[u] = world().column<SkillState>(robot_)[u].skill;

  phys_->restore_initial(env);
  // The case's start: the sub-tasks before its first skill are done.
  const int done = 7 - cfg_.case_id;
  const float dq = done >= 1 ? L::kDrawerTravel : 0.0f;
  phys_->set_joint_position(env, drawer_joint_, dq);
  phys_->set_joint_position(env, door_joint_, done >= 3 ? L::kDoorOpen : 0.0f);
  const float ident[4] = {0, 0, 0, 1};
  const float bx = L::kDrawerOrigin[0] + L::kBoxLocal[0],
              by = L::kDrawerOrigin[1] + L::kBoxLocal[1] - dq;
  float cover[3] = {bx, by, L::kBoxWallTop + L::kCoverThick};
  if (done >= 2) {
    cover[0] = L::kUnpack[0];
    cover[1] = L::kUnpack[1];
    cover[2] = L::kCoverThick;
  }
  phys_->set_body_pose(env, lab_.cover_rb, cover, ident);
  float rack[3] = {L::kRackStart[0], L::kRackStart[1], L::kRackStart[2]};
  if (done >= 6) {
    rack[0] = L::kPushTarget[0];
    rack[1] = L::kPushTarget[1];
  } else if (done >= 4) {
    rack[0] = L::kRackLocation[0];
    rack[1] = L::kRackLocation[1];
  }
  phys_->set_body_pose(env, lab_.rack_rb, rack, ident);
  float vial[3] = {bx, by, 0.015f + L::kVialHalf + 0.001f};
  if (done >= 5) {
    vial[0] = rack[0] + L::kRackHole[0];
    vial[1] = rack[1] + L::kRackHole[1];
    vial[2] = rack[2] + 0.005f + L::kVialHalf + 0.001f;
  }
  phys_->set_body_pose(env, lab_.vial_rb, vial, ident);

  // The hand's start, randomised per axis, reached by IK from the ready posture.
  HandState& hand = world().column<HandState>(robot_)[u];
  hand = HandState{};
  for (int i = 0; i < 3; ++i)
    hand.start[i] = L::kHandNominal[i] + L::kHandRange[i] * (2.0f * rng.uniform() - 1.0f);
  float q[7];
  lab_.arm.solve(Eigen::Vector3f(hand.start[0], hand.start[1], hand.start[2]), 0.0f, kArmReady, q);
  for (int i = 0; i < 7; ++i) phys_->set_joint_position(env, arm_joint_[i], q[i]);
  phys_->set_joint_position(env, finger_joint_[0], 0.04f);
  phys_->set_joint_position(env, finger_joint_[1], 0.04f);
  phys_->sync_transforms(env);
  read_back(env);
  Eigen::Vector3f x = lab_.arm.tcp(q).translation();
  for (int i = 0; i < 3; ++i) {
    hand.pos[i] = x[i];
    hand.start[i] = x[i];  // where IK put it (within a fraction of a millimetre)
  }

  world().column<SkillState>(robot_)[u] = SkillState{};
  TaskProgress& tp = world().column<TaskProgress>(robot_)[u];
  tp = TaskProgress{};
  tp.case_id = cfg_.case_id;
  ObjectsOfInterest& oi = world().column<ObjectsOfInterest>(robot_)[u];
  oi = ObjectsOfInterest{};
  oi.button_pressed = done >= 7 ? 1 : 0;
  compute_oi(env, oi);
  int ndone = 0;
  for (int k = 0; k < kNumOi; ++k) ndone += oi_bits(oi)[k];
  tp.progress = static_cast<float>(ndone);
  // Perception starts from the lab's map: every object where it stands (plus noise), then
  // visibility decides what is updated.
  Perception& per = world().column<Perception>(robot_)[u];
  per = Perception{};
  float p[comp::kNumPerceived][3];
  true_positions(env, p);
  const double sigma = cfg_.noise_cm * 0.01;
  for (int o = 0; o < comp::kNumPerceived; ++o)
    for (int i = 0; i < 3; ++i)
      per.pos[o][i] = p[o][i] + static_cast<float>(sigma > 0 ? sigma * rng.normal() : 0.0);
  true_visibility(env, per.visible);
#ifdef IGE_ROMAN_VISION
  if (vision_) {
    vision_->reset_env(env);
    perceive(env, rng);  // what the camera sees of the start state
  }
#endif
  observe(env);
}

double RomanEnv::normalized_return(double ret) const {
  return std::clamp(ret, 0.0, 1.0);
}
bool RomanEnv::is_success(double ret) const {
  return ret > 0.5;
}

void RomanEnv::state_keys(std::span<uint64_t> out) const {
  for (size_t i = 0; i < out.size(); ++i) {
    const ObjectsOfInterest& o = oi(static_cast<int>(i));
    const Perception& p = perception(static_cast<int>(i));
    uint64_t key = 0;
    const uint8_t* bits = oi_bits(o);
    for (int k = 0; k < kNumOi; ++k) key |= static_cast<uint64_t>(bits[k] != 0) << k;
    for (int k = 0; k < comp::kNumPerceived; ++k)
      key |= static_cast<uint64_t>(p.visible[k] != 0) << (kNumOi + k);
    out[i] = key;
  }
}

std::string RomanEnv::state_text(int env) const {
  const ObjectsOfInterest& o = oi(env);
  const Perception& p = perception(env);
  const HandState& h = hand(env);
  std::string s = "Objects of interest:";
  const uint8_t* bits = oi_bits(o);
  for (int k = 0; k < kNumOi; ++k)
    s += std::string(" ") + oi_name(k) + "=" + (bits[k] ? "true" : "false");
  s += ". visible=";
  bool first = true;
  for (int k = 0; k < comp::kNumPerceived; ++k)
    if (p.visible[k]) {
      s += (first ? "" : ",") + std::string(perceived_name(k));
      first = false;
    }
  char buf[160];
  std::snprintf(buf, sizeof buf,
                ". Hand position: x=%.2f y=%.2f z=%.2f (m); distance to start %.2f m.", h.pos[0],
                h.pos[1], h.pos[2], h.start_distance);
  s += buf;
  return s;
}

const ObjectsOfInterest& RomanEnv::oi(int env) const {
  return const_cast<World&>(world()).column<ObjectsOfInterest>(robot_)[static_cast<size_t>(env)];
}
const Perception& RomanEnv::perception(int env) const {
  return const_cast<World&>(world()).column<Perception>(robot_)[static_cast<size_t>(env)];
}
const HandState& RomanEnv::hand(int env) const {
  return const_cast<World&>(world()).column<HandState>(robot_)[static_cast<size_t>(env)];
}
const SkillState& RomanEnv::skill(int env) const {
  return const_cast<World&>(world()).column<SkillState>(robot_)[static_cast<size_t>(env)];
}
const ObjectsOfInterest& RomanEnv::oi_after_step(int env) const {
  size_t u = static_cast<size_t>(env);
  return (terminated()[u] | truncated()[u]) ? last_oi_[u] : oi(env);
}
const Perception& RomanEnv::perception_after_step(int env) const {
  size_t u = static_cast<size_t>(env);
  return (terminated()[u] | truncated()[u]) ? last_per_[u] : perception(env);
}
int RomanEnv::skill_after_step(int env) const {
  size_t u = static_cast<size_t>(env);
  return (terminated()[u] | truncated()[u]) ? last_skill_[u] : skill(env).skill;
}

double RomanEnv::bytes_per_env() const {
  double b = BatchEnv::bytes_per_env() + static_cast<double>(phys_->bytes_per_env());
#ifdef IGE_ROMAN_VISION
  if (vision_) b += vision_->bytes_per_env();
#endif
  return b;
}

void RomanEnv::raw_physics_steps(int steps) {
  executor().parallel_for(num_envs(), 1, [&](int b, int e) {
    for (int i = b; i < e; ++i) phys_->raw_step(i, steps);
  });
}

double RomanEnv::env_work_seconds() const {
  double s = 0;
  for (double v : work_seconds_) s += v;
  return s;
}

double RomanEnv::physics_seconds() const {
  double s = 0;
  for (double v : physics_seconds_) s += v;
  return s;
}

uint64_t RomanEnv::physics_steps() const {
  uint64_t s = 0;
  for (uint64_t v : steps_taken_) s += v;
  return s;
}

}  // namespace ige::roman

namespace ige {
std::unique_ptr<VecEnv> make_roman_env(const SceneArgs& args, int num_envs, Executor& exec) {
  return std::make_unique<roman::RomanEnv>(roman::parse_config(args), num_envs, exec);
}
}  // namespace ige
