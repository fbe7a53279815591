#include "scenes/roman/roman_env.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "scenes/roman/controller.hpp"
#include "scenes/roman/geometry.hpp"
#include "scenes/roman/perception.hpp"
#include "scenes/roman/systems.hpp"
#ifdef IGE_ROMAN_VISION
#include "systems/vision/vision.hpp"
#endif

namespace ige::roman {

using comp::CameraView;
using comp::EpisodeEnd;
using comp::GatingNoise;
using comp::HandState;
using comp::JointCommand;
using comp::JointState;
using comp::ObjectsOfInterest;
using comp::Perception;
using comp::Pose;
using comp::SkillState;
using comp::TaskProgress;
namespace L = layout;

RomanEnv::RomanEnv(const Config& config, int num_envs, Executor& exec)
    : BatchEnv(num_envs, exec, config.max_episode_steps()), cfg_(config.resolved()) {
  if (cfg_.urdf.empty()) cfg_.urdf = default_urdf_path();
  lab_ = build_lab(physics::load_urdf(cfg_.urdf));
  lab_.spec.dt = 1.0f / static_cast<float>(cfg_.physics_hz);
  // The fast model: besides the kinematic arm, 3 solver iterations instead of 10 and friction of
  // the multibody contacts as two rows instead of Bullet's implicit cone (validated against the
  // full model in tests, README's oracle grid and bench/README.md).
  if (cfg_.arm == ArmMode::kKinematic) {
    lab_.spec.solver_iterations = 3;
    lab_.spec.cone_friction = false;
  }
  lab_.spec.multibodies[static_cast<size_t>(lab_.panda)].kinematic =
      cfg_.arm == ArmMode::kKinematic;
  // The fast model's contact shortcuts, ablated on request (their flags: config.cpp).
  if (cfg_.arm != ArmMode::kKinematic && (!cfg_.kinematic_stall || !cfg_.kinematic_weld))
    throw UsageError(std::string(!cfg_.kinematic_stall ? "--kinematic-stall" : "--kinematic-weld") +
                     " false ablates a shortcut of the fast arm, which --arm dynamic does not " +
                     "have: drop the flag (or set it to true), or give --arm kinematic");
  if (!cfg_.kinematic_stall)
    for (auto& l : lab_.spec.multibodies[static_cast<size_t>(lab_.panda)].links)
      l.stops_at_static = false;
  lab_.spec.kinematic_grasp_collides = !cfg_.kinematic_weld;
  // The fast model's furniture links meet only what moves: their joints hold them clear of the
  // table, so those contacts were rows set up every step that never pushed (bench/README.md).
  for (int mb : {lab_.drawer, lab_.door, lab_.button})
    for (auto& l : lab_.spec.multibodies[static_cast<size_t>(mb)].links)
      l.meets_static = cfg_.furniture_static_contacts != 0;
  phys_ = std::make_unique<physics::PhysicsWorlds>(lab_.spec, num_envs);
  ids_ = lab_ids(lab_, *phys_);
  pt_ = physics::register_tables(world(), *phys_);
  robot_ = world()
               .create_table<HandState, SkillState, Perception, CameraView, ObjectsOfInterest,
                             TaskProgress, GatingNoise>("robot", 1);
  final_ = world().create_table<EpisodeEnd>("robot_final", 1);
  geometry_ = std::make_unique<LabGeometry>(lab_, world(), pt_.bodies, phys_->num_bodies());
  bool camera = cfg_.use_vision;
#ifndef IGE_ROMAN_VISION
  camera = false;  // no Embree in this build: the ground-truth rule
#endif
  perceiver_ = std::make_unique<Perceiver>(
      ids_, *geometry_, num_envs, camera ? Backend::kCamera : Backend::kTruth, cfg_.skill_noise_cm,
      cfg_.camera_width, cfg_.camera_height);
  ctx_ = std::make_unique<Ctx>(Ctx{*this, cfg_, lab_, ids_, *phys_, *perceiver_});
  add_lab_systems(*ctx_, world(), schedule());

  Space obs = Space::box({kObsDim}, -2.0f, 2.0f, observation_labels());
  TaskInfo task;
  task.scene = "roman";
  task.variant = case_variant(cfg_.case_id);
  std::vector<std::string> names;
  for (int k = 0; k < kNumSkills; ++k) names.emplace_back(skill_name(k));
  task.action_names = names;
  task.max_episode_steps = cfg_.max_episode_steps();
  task.goal = task_goal(cfg_.case_id, cfg_.episode_s);
  task.worst_return = 0;  // the returns lie in [0, 1] (a success's +1)
  task.optimal_return = 1;
  finalize(std::move(obs), Space::discrete(kNumSkills, names), std::move(task));
  offer<StateKeys>(this);
  offer<StateTexts>(this);
  offer<SceneGeometry>(geometry_.get());
}

RomanEnv::~RomanEnv() {
  perceiver_.reset();  // its camera reads geometry_, which goes after it
}

const vision::VisionSystem* RomanEnv::vision() const {
  return perceiver_->vision();
}

const Pose* RomanEnv::poses(int env) const {
  return body_poses(env).data();
}
const JointState* RomanEnv::joints(int env) const {
  return joint_states(env).data();
}
std::span<const Pose> RomanEnv::body_poses(int env) const {
  const size_t nb = static_cast<size_t>(phys_->num_bodies());
  return world().column<Pose>(pt_.bodies).subspan(static_cast<size_t>(env) * nb, nb);
}
std::span<const JointState> RomanEnv::joint_states(int env) const {
  const size_t nj = static_cast<size_t>(phys_->num_joints());
  return world().column<JointState>(pt_.joints).subspan(static_cast<size_t>(env) * nj, nj);
}

void RomanEnv::reset_env(int env, Pcg32& rng) {
  const size_t u = static_cast<size_t>(env);
  world().column<EpisodeEnd>(final_)[u] =
      EpisodeEnd{world().column<ObjectsOfInterest>(robot_)[u],
                 world().column<Perception>(robot_)[u], world().column<SkillState>(robot_)[u]};

  phys_->rebuild(env);  // a fresh world: the episode depends on nothing before it
  apply_case_layout(*phys_, lab_, ids_, env, cfg_.case_id);
  // The hand's start, randomised per axis, reached by IK from the ready posture.
  HandState& hand = world().column<HandState>(robot_)[u];
  hand = HandState{};
  for (int i = 0; i < 3; ++i)
    hand.start[i] = L::kHandNominal[i] + L::kHandRange[i] * (2.0f * rng.uniform() - 1.0f);
  float q[7];
  lab_.arm.solve(Eigen::Vector3f(hand.start[0], hand.start[1], hand.start[2]), 0.0f, kArmReady, q);
  for (int i = 0; i < 7; ++i) phys_->set_joint_position(env, ids_.arm_joint[i], q[i]);
  phys_->set_joint_position(env, ids_.finger_joint[0], 0.04f);
  phys_->set_joint_position(env, ids_.finger_joint[1], 0.04f);
  phys_->sync_transforms(env);
  physics::write_back(*phys_, world(), pt_, env);
  JointCommand* cmd = world().column<JointCommand>(pt_.joints).data() +
                      u * static_cast<size_t>(phys_->num_joints());
  std::fill_n(cmd, phys_->num_joints(), JointCommand{});
  Eigen::Vector3f x = lab_.arm.tcp(q).translation();
  for (int i = 0; i < 3; ++i) hand.pos[i] = hand.start[i] = x[i];  // where IK put it

  world().column<SkillState>(robot_)[u] = SkillState{};
  TaskProgress& tp = world().column<TaskProgress>(robot_)[u];
  tp = TaskProgress{};
  tp.case_id = cfg_.case_id;
  ObjectsOfInterest& oi = world().column<ObjectsOfInterest>(robot_)[u];
  oi = ObjectsOfInterest{};
  compute_oi(ids_, poses(env), joints(env), -1, hand, oi);
  tp.progress = static_cast<float>(oi_count(oi));
  world().column<GatingNoise>(robot_)[u].rng =
      Pcg32::from((static_cast<uint64_t>(rng.next_u32()) << 32) | rng.next_u32(), global_env(env));
  perceiver_->reset(env, poses(env), joints(env), world().column<Perception>(robot_)[u],
                    world().column<CameraView>(robot_)[u], rng);
  observe(*ctx_, env, hand, world().column<Perception>(robot_)[u], oi,
          world().column<GatingNoise>(robot_)[u]);
}

bool RomanEnv::is_success(int env, double) const {
  return task_success(oi_after_step(env), cfg_.case_id);
}
double RomanEnv::progress(int env) const {
  return task_progress(oi_after_step(env), cfg_.case_id);
}

void RomanEnv::state_keys(std::span<uint64_t> out) const {
  for (size_t i = 0; i < out.size(); ++i) {
    const ObjectsOfInterest& o = oi(static_cast<int>(i));
    const Perception& p = perception(static_cast<int>(i));
    uint64_t key = 0;
    for (int k = 0; k < kNumOi; ++k) key |= static_cast<uint64_t>(oi_bit(o, k) != 0) << k;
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
  for (int k = 0; k < kNumOi; ++k)
    s += std::string(" ") + oi_name(k) + "=" + (oi_bit(o, k) ? "true" : "false");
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

void RomanEnv::true_positions(int env, float out[comp::kNumPerceived][3]) const {
  anchor_positions(perceiver_->anchors(), body_poses(env).data(), out);
}
void RomanEnv::true_visibility(int env, uint8_t out[comp::kNumPerceived]) const {
  float p[comp::kNumPerceived][3];
  true_positions(env, p);
  roman::true_visibility(p, joint_states(env)[static_cast<size_t>(ids_.door_joint)].q, out);
}

const ObjectsOfInterest& RomanEnv::oi(int env) const {
  return world().column<ObjectsOfInterest>(robot_)[static_cast<size_t>(env)];
}
const Perception& RomanEnv::perception(int env) const {
  return world().column<Perception>(robot_)[static_cast<size_t>(env)];
}
const CameraView& RomanEnv::camera_view(int env) const {
  return world().column<CameraView>(robot_)[static_cast<size_t>(env)];
}
const HandState& RomanEnv::hand(int env) const {
  return world().column<HandState>(robot_)[static_cast<size_t>(env)];
}
const SkillState& RomanEnv::skill(int env) const {
  return world().column<SkillState>(robot_)[static_cast<size_t>(env)];
}
const comp::Grasp& RomanEnv::grasp(int env) const {
  return world().column<comp::Grasp>(pt_.grasps)[static_cast<size_t>(env)];
}
const ObjectsOfInterest& RomanEnv::oi_after_step(int env) const {
  const size_t u = static_cast<size_t>(env);
  return (terminated()[u] | truncated()[u]) ? world().column<EpisodeEnd>(final_)[u].oi : oi(env);
}
const Perception& RomanEnv::perception_after_step(int env) const {
  const size_t u = static_cast<size_t>(env);
  return (terminated()[u] | truncated()[u]) ? world().column<EpisodeEnd>(final_)[u].perception
                                            : perception(env);
}
int RomanEnv::skill_after_step(int env) const {
  const size_t u = static_cast<size_t>(env);
  return (terminated()[u] | truncated()[u]) ? world().column<EpisodeEnd>(final_)[u].skill.skill
                                            : skill(env).skill;
}

uint64_t RomanEnv::state_hash() const {
  StateHasher h;
  h.add(BatchEnv::state_hash());
#ifdef IGE_ROMAN_VISION
  if (perceiver_->vision()) h.add(perceiver_->vision()->state_hash());
#endif
  return h.digest();
}

double RomanEnv::bytes_per_env() const {
  return BatchEnv::bytes_per_env() + static_cast<double>(phys_->bytes_per_env()) +
         perceiver_->bytes_per_env();
}

void RomanEnv::raw_physics_steps(int steps) {
  executor().parallel_for(num_envs(), 1, [&](int b, int e) {
    for (int i = b; i < e; ++i) phys_->raw_step(i, steps);
  });
}

namespace {

// SceneInfo::step_fields: the state the step ended in (before an auto-reset): skill, OI states,
// visible objects, what the skills perceive, the gating observation and the true positions.
nlohmann::json step_fields(const VecEnv& env, int i) {
  const auto& re = scene_env<RomanEnv>(env, "roman");
  nlohmann::json row = nlohmann::json::object();
  row["skill"] = skill_name(re.skill_after_step(i));
  const comp::ObjectsOfInterest& oi = re.oi_after_step(i);
  nlohmann::json o = nlohmann::json::object();
  for (int k = 0; k < kNumOi; ++k) o[oi_name(k)] = oi_bit(oi, k) != 0;
  row["oi"] = o;
  nlohmann::json vis = nlohmann::json::array();
  const comp::Perception& per = re.perception_after_step(i);
  for (int k = 0; k < comp::kNumPerceived; ++k)
    if (per.visible[k]) vis.push_back(perceived_name(k));
  row["visible"] = vis;
  // What the skills perceive: the filtered camera estimate of each anchor (m).
  nlohmann::json est = nlohmann::json::object();
  for (int k = 0; k < comp::kNumPerceived; ++k)
    est[perceived_name(k)] = {per.pos[k][0], per.pos[k][1], per.pos[k][2]};
  row["perceived_pos"] = est;
  // The gating observation exactly as the policy sees it (the last one of a finished episode).
  const size_t d = env.observation_space().flat_size(), u = static_cast<size_t>(i);
  const bool done = env.terminated()[u] || env.truncated()[u];
  auto obs = (done ? env.final_observations() : env.observations()).subspan(u * d, d);
  row["obs"] = std::vector<float>(obs.begin(), obs.end());
  // The true anchor positions (m); not on an episode's last step (the env has reset by then).
  if (!done) {
    float pos[comp::kNumPerceived][3];
    re.true_positions(i, pos);
    nlohmann::json tp = nlohmann::json::object();
    for (int k = 0; k < comp::kNumPerceived; ++k)
      tp[perceived_name(k)] = {pos[k][0], pos[k][1], pos[k][2]};
    row["true_pos"] = tp;
  }
  return row;
}

}  // namespace

const SceneInfo& scene_info() {
  static const SceneInfo info = [] {
    SceneInfo i;
    i.name = "roman";
    i.summary = "the ROMAN lab: a Panda's gating network over seven skills";
    i.flags = scene_flags();
    // Seconds of physics per decision: far fewer, longer-lived envs than DeepSea, so short
    // rollouts and many epochs per sample. Two value heads: the intrinsic reward at gamma 0.9,
    // an effective horizon of about one skill, so a decision's bonus is credited to that
    // decision rather than spread over the many after it; the task's +1 at 0.99, so it still
    // reaches the first of case 7's forty-odd decisions (at 0.9 it would be worth about 0.01
    // there). Every method trains with these.
    // The count baseline over continuous observations: SimHash codes (Tang et al. 2017).
    i.train_defaults = {{"ppo",
                         {{"num_envs", 64},
                          {"rollout_steps", 8},
                          {"epochs", 8},
                          {"lr", 1e-3},
                          {"gamma", 0.99},
                          {"intrinsic_head", true},
                          {"gamma_intrinsic", 0.9}}},
                        {"intrinsic", {{"count_hash", "simhash"}}},
                        {"eval_envs", 16},
                        // A default run's budget: 200 updates of 64 envs x 8 decisions.
                        {"env_steps", 102400}};
    i.make = [](const SceneArgs& args, int num_envs, Executor& exec) -> std::unique_ptr<VecEnv> {
      return std::make_unique<RomanEnv>(parse_config(args), num_envs, exec);
    };
    i.paper_seeds = [](const SceneArgs&) { return 5; };  // the paper's ROMAN runs
    // What each revision changed:
    // 2: the fast model's 3 solver iterations and friction rows.
    // 3: the fast model's physics at 400 Hz.
    // 4: the fast model's furniture links meet no static body.
    // 5: the kinematic arm by default (before: the dynamic one).
    // 6: every reset builds the env's Bullet world afresh (before, contact caches, broadphase
    //    pairs and sleep timers carried over from the last episode); runs can be resumed.
    i.revision = "6";
    // Revision 5 differs from 6 in more than defaults (what a reset keeps), as 2 from 3; among
    // 3-5 only the arm model's defaults changed (config.cpp's args_of_revision).
    i.exact_since = "6";
    i.args_of_revision = args_of_revision;
    // The next skill the case needs, from the true OI states.
    i.oracle = [](const VecEnv& env, int e) -> int32_t {
      const auto* r = dynamic_cast<const RomanEnv*>(&env);
      IGE_ASSERT(r != nullptr, "roman's oracle takes a ROMAN env");
      return oracle_action(r->oi(e));
    };
    i.stuck_at = [](const VecEnv& env, int e) -> std::string {
      const auto* r = dynamic_cast<const RomanEnv*>(&env);
      IGE_ASSERT(r != nullptr, "roman's stuck_at takes a ROMAN env");
      return skill_name(oracle_action(r->oi_after_step(e)));
    };
    i.step_fields = [](const VecEnv& env, int e) { return step_fields(env, e); };
    i.vision = [](const VecEnv& env) { return scene_env<RomanEnv>(env, "roman").vision(); };
    // The flags as the env resolved them.
    i.run_fields = [](const VecEnv& env) {
      return resolved_fields(scene_env<RomanEnv>(env, "roman").config());
    };
    i.rules = [](const SceneArgs& args) { return task_rules(parse_config(args).case_id); };
    // Films: a frame every few of a decision's physics steps; the HUD shows the case and the OI
    // states.
    i.film_clock = [](const VecEnv& env) {
      const Config& c = scene_env<RomanEnv>(env, "roman").config();
      return SceneClock{
          c.decision_steps,
          static_cast<double>(c.physics_hz > 0 ? c.physics_hz : default_physics_hz(c.arm))};
    };
    i.film_hud = [](const VecEnv& env, bool after_step) {
      static const char* const kOiLabels[kNumOi] = {"drawer", "cover",    "door",  "rack",
                                                    "vial",   "conveyor", "button"};
      const auto& re = scene_env<RomanEnv>(env, "roman");
      SceneHud h;
      h.title = "ROMAN case " + std::to_string(re.config().case_id);
      h.action_word = "skill";
      const comp::ObjectsOfInterest& oi = after_step ? re.oi_after_step(0) : re.oi(0);
      for (int k = 0; k < kNumOi; ++k) h.marks.emplace_back(kOiLabels[k], oi_bit(oi, k) != 0);
      return h;
    };
    return i;
  }();
  return info;
}

}  // namespace ige::roman
