// The ROMAN lab: the arm model against Bullet, bad flags, each skill from randomised starts, the
// physical order of the task, ground-truth visibility, and thread-count independence.
#include <doctest/doctest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "engine/error.hpp"
#include "scenes/registry.hpp"
#include "scenes/roman/perception.hpp"
#include "scenes/roman/roman_env.hpp"
#include "systems/physics/physics.hpp"

using namespace ige;
using roman::RomanEnv;

namespace {

// Runs `skill` in every env for up to `decisions` decisions (1 s each), stopping early once all
// envs have its OI state; returns how many did.
int run_skill(RomanEnv& env, int skill, int decisions) {
  const int n = env.num_envs();
  std::vector<int32_t> act(static_cast<size_t>(n), skill);
  std::vector<uint8_t> ok(static_cast<size_t>(n), 0);
  for (int d = 0; d < decisions; ++d) {
    env.step(act);
    int done = 0;
    for (int i = 0; i < n; ++i) {
      if (roman::oi_bit(env.oi_after_step(i), skill)) ok[static_cast<size_t>(i)] = 1;
      done += ok[static_cast<size_t>(i)];
    }
    if (done == n) break;
  }
  int c = 0;
  for (auto v : ok) c += v;
  return c;
}

}  // namespace

TEST_CASE("the arm model's forward kinematics matches the Bullet multibody built from the URDF") {
  Executor exec(1);
  roman::Config cfg;
  RomanEnv env(cfg, 1, exec);
  env.reset(3);
  // reset() put the TCP at the randomised start by IK; Bullet's hand link must agree with the
  // Eigen chain to a fraction of a millimetre.
  const auto& lab = env.lab();
  const int hand = env.physics().body_index(lab.panda, lab.arm.hand_link);
  const comp::Pose& hp = env.body_poses(0)[static_cast<size_t>(hand)];
  Eigen::Quaternionf q(hp.quat[3], hp.quat[0], hp.quat[1], hp.quat[2]);
  Eigen::Vector3f tcp = Eigen::Vector3f(hp.pos[0], hp.pos[1], hp.pos[2]) +
                        q * Eigen::Vector3f(0, 0, roman::layout::kTcp);
  const auto& h = env.hand(0);
  for (int i = 0; i < 3; ++i) CHECK(tcp[i] == doctest::Approx(h.start[i]).epsilon(1e-3));
  // Gripper pointing down.
  Eigen::Vector3f z = q * Eigen::Vector3f::UnitZ();
  CHECK(z[2] < -0.99f);
}

TEST_CASE("a run's flags as its revision trained it: before 5 no --arm meant dynamic") {
  const auto& of = roman::scene_info().args_of_revision;
  REQUIRE(of);
  CHECK(of(roman::scene_info().revision, {}).count("arm") == 0);  // today's default: kinematic
  CHECK(of("4", {}).at("arm") == "dynamic");
  CHECK(of("", {}).at("arm") == "dynamic");
  CHECK(of("4", {{"arm", "kinematic"}}).at("arm") == "kinematic");
  CHECK(of("3", {{"arm", "kinematic"}}).at("static-contacts") == "true");
}

TEST_CASE("the rates follow the arm model unless given: one decision per simulated second") {
  auto rates = [](SceneArgs a) {
    const roman::Config c = roman::parse_config(a).resolved();
    return std::vector<int>{c.physics_hz, c.decision_steps, c.control_every, c.perceive_every,
                            c.max_episode_steps()};
  };
  // The default arm is the kinematic one (the model of every ROMAN result).
  CHECK(rates({}) == std::vector<int>{400, 400, 4, 40, 240});
  CHECK(rates({{"arm", "kinematic"}}) == std::vector<int>{400, 400, 4, 40, 240});
  CHECK(rates({{"arm", "dynamic"}}) == std::vector<int>{1000, 1000, 10, 100, 240});
  CHECK(rates({{"arm", "kinematic"}, {"physics-hz", "1000"}}) ==
        std::vector<int>{1000, 1000, 10, 100, 240});
  CHECK(rates({{"arm", "kinematic"}, {"decision-steps", "100"}}) ==
        std::vector<int>{400, 100, 4, 40, 960});
  // The furniture's table contacts follow the arm model too; the camera is the same for both.
  auto camera = [](SceneArgs a) {
    const roman::Config c = roman::parse_config(a).resolved();
    return std::vector<int>{c.camera_width, c.camera_height, c.furniture_static_contacts};
  };
  CHECK(camera({}) == std::vector<int>{160, 120, 0});
  CHECK(camera({{"arm", "dynamic"}}) == std::vector<int>{160, 120, 1});
  CHECK(camera({{"arm", "kinematic"}}) == std::vector<int>{160, 120, 0});
  CHECK(camera({{"arm", "kinematic"}, {"camera-px", "80x60"}, {"static-contacts", "true"}}) ==
        std::vector<int>{80, 60, 1});
  CHECK(roman::camera_min_pixels(160, 120) == 4);
  CHECK(roman::camera_min_pixels(80, 60) == 1);
  CHECK(roman::camera_min_pixels(320, 240) == 16);
  for (const char* bad : {"80", "80x", "x60", "80x60x", "4x3", "80 x 60", "1e3x60"}) {
    CAPTURE(bad);
    CHECK_THROWS_WITH_AS(roman::parse_config({{"camera-px", bad}}),
                         doctest::Contains("WIDTHxHEIGHT"), UsageError);
  }
  // The env keeps the resolved config, and its physics steps at that rate.
  Executor exec(1);
  roman::Config k;
  k.arm = roman::ArmMode::kKinematic;
  RomanEnv env(k, 1, exec);
  CHECK(env.config().physics_hz == 400);
  CHECK(env.config().decision_steps == 400);
  CHECK(env.physics().dt() == doctest::Approx(1.0f / 400));
}

TEST_CASE("bad roman flags are usage errors naming the flag") {
  auto expect = [](SceneArgs a, const char* flag) {
    try {
      roman::parse_config(a);
      FAIL("no error for " << flag);
    } catch (const UsageError& e) {
      CHECK(std::string(e.what()).find(flag) != std::string::npos);
    }
  };
  expect({{"case", "0"}}, "--case");
  expect({{"case", "8"}}, "--case");
  expect({{"noise-cm", "-0.5"}}, "--noise-cm");
  expect({{"noise-cm", "3"}}, "--noise-cm");
  expect({{"decision-steps", "0"}}, "--decision-steps");
  expect({{"skill-noise-cm", "2.5"}}, "--skill-noise-cm");
  expect({{"arm", "soft"}}, "--arm");
  expect({{"perception", "lidar"}}, "--perception");
  Executor exec(1);
  CHECK_THROWS_AS(make_env("roman", {{"urdf", "/nonexistent.urdf"}}, 1, exec), UsageError);
  // The fast arm's ablations are refused with the full arm, which has neither shortcut.
  for (const char* flag : {"kinematic-stall", "kinematic-weld"}) {
    try {
      make_env("roman", {{"arm", "dynamic"}, {flag, "false"}}, 1, exec);
      FAIL("no error for --" << flag << " with --arm dynamic");
    } catch (const UsageError& e) {
      const std::string what = e.what();
      CHECK(what.find(std::string("--") + flag) != std::string::npos);
      CHECK(what.find("--arm kinematic") != std::string::npos);
    }
  }
  // An unknown skill index is refused before it reaches the env.
  auto env = make_env("roman", {}, 1, exec);
  int32_t bad = 7;
  CHECK_FALSE(env->check_actions(std::span<const int32_t>(&bad, 1)).empty());
}

TEST_CASE("each skill alone does its sub-task from >= 95 % of 20 randomised starts within 10 s") {
  Executor exec(2);
  for (int skill = 0; skill < roman::kNumSkills; ++skill) {
    const std::string name = roman::skill_name(skill);
    CAPTURE(name);
    roman::Config cfg;
    cfg.case_id = roman::kNumSkills - skill;  // the earlier sub-tasks are done, this one is next
    RomanEnv env(cfg, 20, exec);
    env.reset(100 + static_cast<uint64_t>(skill));
    for (int i = 0; i < 20; ++i) REQUIRE_FALSE(roman::oi_bit(env.oi(i), skill));
    CHECK(run_skill(env, skill, 10) >= 19);
  }
}

TEST_CASE("a skill run out of order fails physically, with either arm model") {
  Executor exec(2);
  for (roman::ArmMode arm : {roman::ArmMode::kDynamic, roman::ArmMode::kKinematic}) {
    const std::string mode = roman::arm_mode_name(arm);
    CAPTURE(mode);
    roman::Config cfg;  // case 7: drawer shut, cover on, door shut
    cfg.arm = arm;
    RomanEnv env(cfg, 4, exec);
    env.reset(7);
    const auto& lab = env.lab();
    const int vial = env.physics().rigid_body_index(lab.vial_rb);
    const int rack = env.physics().rigid_body_index(lab.rack_rb);
    float vial0[3], rack0[3];
    std::memcpy(vial0, env.body_poses(0)[static_cast<size_t>(vial)].pos, sizeof vial0);
    std::memcpy(rack0, env.body_poses(1)[static_cast<size_t>(rack)].pos, sizeof rack0);
    // Envs 0, 2: PickInsert with the drawer shut; envs 1, 3: PickPlace with the door shut.
    std::vector<int32_t> act = {roman::kPickInsert, roman::kPickPlace, roman::kPickInsert,
                                roman::kPickPlace};
    for (int d = 0; d < 10; ++d) env.step(act);
    for (int i : {0, 2}) {
      CHECK_FALSE(env.oi(i).vial_in_rack);
      const float* v = env.body_poses(i)[static_cast<size_t>(vial)].pos;
      CHECK(std::abs(v[0] - vial0[0]) + std::abs(v[1] - vial0[1]) < 0.01f);  // still in the box
      CHECK(v[2] < 0.1f);
    }
    for (int i : {1, 3}) {
      CHECK_FALSE(env.oi(i).rack_placed);
      const float* r = env.body_poses(i)[static_cast<size_t>(rack)].pos;
      CHECK(std::abs(r[0] - rack0[0]) + std::abs(r[1] - rack0[1]) < 0.02f);  // still in the cabinet
    }
  }
}

TEST_CASE("a finished skill selected again starts afresh until its sub-task is done") {
  Executor exec(2);
  roman::Config cfg;  // case 7: PickInsert with the drawer shut cannot succeed
  cfg.arm = roman::ArmMode::kKinematic;
  RomanEnv env(cfg, 2, exec);
  env.reset(3);
  std::vector<int32_t> act = {roman::kPickInsert, roman::kPickInsert};
  env.step(act);
  REQUIRE(env.skill(0).num_phases > 0);
  int d = 0;
  for (; d < 40 && env.skill(0).phase < env.skill(0).num_phases; ++d) env.step(act);
  REQUIRE(env.skill(0).phase >= env.skill(0).num_phases);  // the plan ran out, vial not racked
  REQUIRE_FALSE(env.oi(0).vial_in_rack);
  env.step(act);
  CHECK(env.skill(0).decisions == 1);  // planned again from what the camera sees now
  CHECK(env.skill(0).phase < env.skill(0).num_phases);

  // Pull opens the drawer: once its plan ran out, selecting it again goes on doing nothing.
  std::vector<int32_t> pull = {roman::kPull, roman::kPull};
  for (d = 0; d < 20 && !(env.oi(1).drawer_open && env.skill(1).phase >= env.skill(1).num_phases);
       ++d)
    env.step(pull);
  REQUIRE(env.oi(1).drawer_open);
  REQUIRE(env.skill(1).phase >= env.skill(1).num_phases);
  const int before = env.skill(1).decisions;
  env.step(pull);
  CHECK(env.skill(1).decisions == before + 1);  // done: it stays finished
}

TEST_CASE("Pull started again on a half-open drawer opens it without pulling past the stop") {
  // A gating network may interrupt Pull and come back to it (a trained one did): the plan then
  // starts from the half-open drawer and must end at the rail's open end, not a full travel on.
  Executor exec(2);
  for (auto arm : {roman::ArmMode::kKinematic, roman::ArmMode::kDynamic}) {
    CAPTURE(arm == roman::ArmMode::kKinematic);
    roman::Config cfg;  // case 7: the drawer shut
    cfg.arm = arm;
    constexpr int n = 4;
    RomanEnv env(cfg, n, exec);
    env.reset(11);
    const size_t d = env.observation_space().flat_size();
    std::vector<int32_t> pull(n, roman::kPull), drop(n, roman::kPickDrop);
    for (int k = 0; k < 3; ++k) env.step(pull);  // grasped and pulling
    float pos[comp::kNumPerceived][3];
    for (int i = 0; i < n; ++i) {
      env.true_positions(i, pos);
      CAPTURE(i);
      REQUIRE(pos[roman::kPDrawerHandle][1] < 0.27f);  // on its way out
      REQUIRE_FALSE(env.oi(i).drawer_open);
    }
    env.step(drop);  // interrupted: it lets go and lifts
    float min_y = 1;
    std::vector<uint8_t> open(n, 0);
    for (int k = 0; k < 8; ++k) {
      env.step(pull);
      for (int i = 0; i < n; ++i) {
        min_y = std::min(min_y, env.observations()[static_cast<size_t>(i) * d + 1]);  // hand y
        open[static_cast<size_t>(i)] |= env.oi(i).drawer_open;
      }
    }
    const float open_y = roman::layout::kDrawerOrigin[1] + roman::layout::kDrawerHandleLocal[1] -
                         roman::layout::kDrawerTravel;
    CAPTURE(min_y);
    CHECK(min_y > open_y - 0.015f);  // the hand stayed at the handle, not beyond the stop
    for (int i = 0; i < n; ++i) CHECK(open[static_cast<size_t>(i)]);
  }
}

TEST_CASE("a skill interrupted while it carries an object: set down, taken up again, finished") {
  // A learning gating network switches skills at any decision. What the hand carries is set down
  // below it (dropped from the air the vial tips over and cannot be picked again), and the
  // interrupted skill, selected again, picks it up where it now stands. A rack set down outside
  // the cabinet is taken from above; RotateOpen on an open door leaves it as it is.
  Executor exec(2);
  for (auto arm : {roman::ArmMode::kKinematic, roman::ArmMode::kDynamic}) {
    CAPTURE(arm == roman::ArmMode::kKinematic);
    for (int skill : {roman::kPickInsert, roman::kPickPlace}) {
      CAPTURE(skill);
      roman::Config cfg;
      cfg.case_id = skill == roman::kPickInsert ? 3 : 4;
      cfg.arm = arm;
      constexpr int n = 3;
      RomanEnv env(cfg, n, exec);
      env.reset(21);
      INFO("seed 21, 3 envs");
      const int obj = skill == roman::kPickInsert ? roman::kPVial : roman::kPRack;
      std::vector<int32_t> act(n, skill), pull(n, roman::kPull), rot(n, roman::kRotateOpen);
      float pos[comp::kNumPerceived][3];
      std::vector<uint8_t> lifted(n, 0);
      for (int k = 0; k < 10; ++k) {
        bool all = true;
        for (int i = 0; i < n; ++i) {
          env.true_positions(i, pos);
          lifted[static_cast<size_t>(i)] |= pos[obj][2] > (obj == roman::kPVial ? 0.15f : 0.06f);
          all = all && lifted[static_cast<size_t>(i)];
        }
        if (all) break;
        env.step(act);
      }
      for (int i = 0; i < n; ++i) REQUIRE(lifted[static_cast<size_t>(i)]);  // carried
      for (int k = 0; k < 3; ++k) env.step(pull);                           // interrupted: set down
      for (int k = 0; k < 2; ++k) env.step(rot);
      for (int i = 0; i < n; ++i) {
        CAPTURE(i);
        env.true_positions(i, pos);
        CHECK(pos[obj][2] < 0.1f);  // let go of
        CHECK(env.oi(i).door_open);
        CHECK_FALSE(roman::oi_bit(env.oi(i), skill));
      }
      // One of the kinematic arm's vials lands between the box and the drawer's front, where the
      // fingers cannot reach down round it (noted in the README).
      CHECK(run_skill(env, skill, 20) >= n - 1);
    }
  }
}

TEST_CASE("visibility follows the scene: hidden in the shut drawer and cabinet, seen when out") {
  Executor exec(1);
  roman::Config c7;
  RomanEnv shut(c7, 1, exec);
  shut.reset(1);
  uint8_t vis[comp::kNumPerceived];
  shut.true_visibility(0, vis);
  CHECK_FALSE(vis[roman::kPVial]);
  CHECK_FALSE(vis[roman::kPBoxCover]);
  CHECK_FALSE(vis[roman::kPRack]);
  CHECK(vis[roman::kPDrawerHandle]);
  CHECK(vis[roman::kPDoorHandle]);
  CHECK(vis[roman::kPButton]);
  for (int k = 0; k < comp::kNumPerceived; ++k) CHECK(shut.perception(0).visible[k] == vis[k]);
  roman::Config c2;
  c2.case_id = 2;  // drawer open, cover off, rack out with the vial in it
  RomanEnv open(c2, 1, exec);
  open.reset(1);
  open.true_visibility(0, vis);
  for (int k = 0; k < comp::kNumPerceived; ++k) CHECK(vis[k]);
  // The ray-cast camera agrees with the ground truth in both states.
  CHECK(shut.vision() != nullptr);
  for (int k = 0; k < comp::kNumPerceived; ++k) CHECK(open.perception(0).visible[k] == vis[k]);
  CHECK(open.oi(0).vial_in_rack);
  CHECK_FALSE(open.oi(0).rack_on_conveyor);
  CHECK(open.state_text(0).find("vial_in_rack=true") != std::string::npos);
  CHECK(open.state_text(0).find("button_pressed=false") != std::string::npos);
  CHECK(open.state_text(0).find("visible=vial,rack,drawer_handle,box_cover,door_handle,button") !=
        std::string::npos);
}

TEST_CASE("the same seed gives the same state hash with 1 and 2 threads") {
  auto run = [](int threads) {
    Executor exec(threads);
    roman::Config cfg;
    cfg.noise_cm = 1.0;
    RomanEnv env(cfg, 4, exec);
    env.reset(11);
    std::vector<int32_t> act = {0, 2, 6, 3};
    for (int d = 0; d < 3; ++d) env.step(act);
    return env.state_hash();
  };
  CHECK(run(1) == run(2));
}

// A snapshot holds each env's rows as its episode began and the actions since; a load replays
// them (reset_env builds the Bullet world afresh). Episodes of 6 s: every env is reset mid-run.
TEST_CASE("a snapshot mid-episode resumes to the unbroken run, either arm model") {
  for (roman::ArmMode arm : {roman::ArmMode::kKinematic, roman::ArmMode::kDynamic}) {
    CAPTURE(roman::arm_mode_name(arm));
    roman::Config cfg;
    cfg.arm = arm;
    cfg.case_id = 7;
    cfg.episode_s = 6;
    cfg.noise_cm = 1.0;
    const int before = 4, after = arm == roman::ArmMode::kKinematic ? 8 : 4;  // decisions
    Pcg32 pick = Pcg32::from(5, 0);
    std::vector<std::vector<int32_t>> acts;
    for (int d = 0; d < before + after; ++d) {
      std::vector<int32_t> a(4);
      for (auto& x : a) x = static_cast<int32_t>(pick.next_u32() % roman::kNumSkills);
      acts.push_back(a);
    }
    // Another thread count on each side: the kinematic run replays on 1 thread, the dynamic one
    // on 2 (the envs' replays side by side).
    const bool kin = arm == roman::ArmMode::kKinematic;
    Executor first(kin ? 2 : 1), second(kin ? 1 : 2);
    RomanEnv whole(cfg, 4, first);
    whole.reset(17);
    ByteWriter at;
    std::vector<uint64_t> hashes;
    for (int d = 0; d < before + after; ++d) {
      if (d == before) whole.save_state(at);
      whole.step(acts[static_cast<size_t>(d)]);
      if (d >= before) hashes.push_back(whole.state_hash());
    }
    RomanEnv resumed(cfg, 4, second);
    resumed.reset(99);  // whatever it held is replaced
    ByteReader in(at.data(), "snapshot");
    resumed.load_state(in);
    for (int d = before; d < before + after; ++d) {
      resumed.step(acts[static_cast<size_t>(d)]);
      CHECK(resumed.state_hash() == hashes[static_cast<size_t>(d - before)]);
    }
    // Another task's lab replays the same actions elsewhere: refused, naming the replay.
    roman::Config other = cfg;
    other.case_id = 3;
    RomanEnv wrong(other, 4, second);
    wrong.reset(17);
    ByteReader again(at.data(), "snapshot");
    CHECK_THROWS_WITH_AS(wrong.load_state(again), doctest::Contains("did not end in the saved"),
                         UsageError);
  }
}

// The grasp is World data (the "grasps" row), so a snapshot taken while the hand holds the
// drawer's handle carries it and the load's replay of the episode must end in it (apply_grasps
// makes Bullet's constraint again): the resumed env holds the same grasp, in its row and in
// Bullet, hashes the same (the hash sees the row) and steps on as the unbroken run, with either
// arm model.
TEST_CASE("grasp data round-trips through a snapshot taken mid-grasp, either arm model") {
  for (roman::ArmMode arm : {roman::ArmMode::kKinematic, roman::ArmMode::kDynamic}) {
    CAPTURE(roman::arm_mode_name(arm));
    roman::Config cfg;
    cfg.arm = arm;
    cfg.case_id = 7;
    Executor exec(2);
    RomanEnv whole(cfg, 2, exec);
    whole.reset(23);
    const std::vector<int32_t> pull(2, roman::kPull);
    int d = 0;
    while (d < 6 && (whole.grasp(0).object < 0 || whole.grasp(1).object < 0)) {
      whole.step(pull);
      ++d;
    }
    REQUIRE(whole.grasp(0).object == whole.indices().drawer_body);
    REQUIRE(whole.grasp(1).object == whole.indices().drawer_body);
    CHECK(whole.grasp(0).pending == 0);  // made real by apply_grasps
    ByteWriter at;
    whole.save_state(at);
    RomanEnv resumed(cfg, 2, exec);
    resumed.reset(5);
    ByteReader in(at.data(), "snapshot");
    resumed.load_state(in);
    CHECK(resumed.state_hash() == whole.state_hash());
    for (int i = 0; i < 2; ++i) {
      CHECK(std::memcmp(&resumed.grasp(i), &whole.grasp(i), sizeof(comp::Grasp)) == 0);
      CHECK(resumed.physics().grasp(i).object == whole.indices().drawer_body);
    }
    // The state hash sees the grasp row: another pivot is another state.
    World& w = resumed.world();
    comp::Grasp& row = w.column<comp::Grasp>(w.table_of<comp::Grasp>())[0];
    const comp::Grasp held = row;
    row.pivot[2] += 0.01f;
    CHECK(resumed.state_hash() != whole.state_hash());
    row = held;
    // Then the drawer is let go of (PickDrop's new plan) and the cover is taken: step by step
    // the same.
    const std::vector<int32_t> pick(2, roman::kPickDrop);
    for (int k = 0; k < 3; ++k) {
      whole.step(k == 0 ? pull : pick);
      resumed.step(k == 0 ? pull : pick);
      CHECK(resumed.state_hash() == whole.state_hash());
      CHECK(resumed.grasp(0).object == whole.grasp(0).object);
    }
  }
}

TEST_CASE("geometry lists every shape with the object names vision and render need") {
  Executor exec(1);
  roman::Config cfg;
  RomanEnv env(cfg, 2, exec);
  env.reset(0);
  const SceneGeometry* g = env.capability<SceneGeometry>();
  REQUIRE(g);
  auto names = g->object_names();
  for (const char* n : {"vial", "rack", "drawer_handle", "box_cover", "door_handle", "button"})
    CHECK(std::find(names.begin(), names.end(), n) != names.end());
  std::vector<ShapeInstance> a, b;
  g->shapes(0, a);
  g->shapes(1, b);
  CHECK(a.size() == b.size());
  CHECK(a.size() > 40);
  bool robot = false;
  for (const auto& s : a) robot |= s.category == ShapeInstance::Category::kActor;
  CHECK(robot);
}

TEST_CASE("--observation booleans zeroes the continuous values and makes the noise axis inert") {
  // Two batches of the same seed and actions, one with the robustness noise at 2 cm: with the
  // booleans observation their observations are equal at every step and the 22 continuous values
  // are 0; with the full one the noise shows in the object positions.
  Executor exec(1);
  auto observe = [&](const char* observation, const char* noise) {
    auto env = make_env(
        "roman",
        {{"case", "2"}, {"perception", "truth"}, {"observation", observation}, {"noise-cm", noise}},
        2, exec);
    env->reset(5);
    std::vector<float> all(env->observations().begin(), env->observations().end());
    const std::vector<int32_t> act{1, 0};  // PickDrop, Pull
    for (int d = 0; d < 3; ++d) {
      env->step(act);
      all.insert(all.end(), env->observations().begin(), env->observations().end());
    }
    return all;
  };
  const auto quiet = observe("booleans", "0"), noisy = observe("booleans", "2");
  CHECK(quiet == noisy);
  const size_t d = static_cast<size_t>(roman::kObsDim);
  bool some_flag_set = false;
  for (size_t row = 0; row < quiet.size() / d; ++row) {
    for (size_t j = 0; j < 26; ++j) CHECK(quiet[row * d + j] == 0.0f);  // hand and positions
    CHECK(quiet[row * d + 27] == 0.0f);                                 // start distance
    for (size_t j = 28; j < d; ++j) some_flag_set |= quiet[row * d + j] != 0.0f;
  }
  CHECK(some_flag_set);  // the OI and visibility flags are still there
  CHECK(observe("full", "0") != observe("full", "2"));
  CHECK_THROWS_WITH_AS(make_env("roman", {{"observation", "pixels"}}, 1, exec),
                       doctest::Contains("--observation"), UsageError);
}

namespace {

// Body `body`'s pose in the hand's frame: its position and its rotation relative to the hand.
struct InHand {
  Eigen::Vector3f p;
  Eigen::Quaternionf q;
};

Eigen::Quaternionf quat(const comp::Pose& x) {
  return Eigen::Quaternionf(x.quat[3], x.quat[0], x.quat[1], x.quat[2]);
}

InHand in_hand(const comp::Pose& hand, const comp::Pose& body) {
  const Eigen::Quaternionf qh = quat(hand);
  const Eigen::Vector3f d = Eigen::Vector3f(body.pos) - Eigen::Vector3f(hand.pos);
  return {qh.conjugate() * d, qh.conjugate() * quat(body)};
}

float distance(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return (a - b).norm();
}

// The angle (degrees) of the rotation between two unit quaternions.
float angle_deg(const Eigen::Quaternionf& a, const Eigen::Quaternionf& b) {
  return a.angularDistance(b) * 57.29578f;
}

}  // namespace

TEST_CASE("lift and hold: a grasped vial, rack and cover stay put in the hand, either arm model") {
  // The fast model welds what the hand holds to it (the fingers stop colliding with it); the full
  // model holds it with the same force-limited constraint and fingers that still collide. Each
  // skill lifts its object, then the arm is stopped (every joint's velocity target 0) and the
  // lab simulated 3 s more by the physics alone: the object must still be held, not fall, and
  // keep its place (2 mm) and orientation (2 degrees) in the hand; both models must carry it at
  // the same place in the hand (1 cm, 10 degrees). Seen at seed 31: slip 0.1-1.2 mm, turn under
  // 0.1 degree, the two models' places 0.5-3.4 mm apart.
  Executor exec(2);
  struct Lift {
    int skill, case_id, object;  // object: roman::kP* index
  };
  const Lift lifts[] = {{roman::kPickInsert, 3, roman::kPVial},
                        {roman::kPickPlace, 4, roman::kPRack},
                        {roman::kPickDrop, 6, roman::kPBoxCover}};
  for (const Lift& l : lifts) {
    CAPTURE(l.skill);
    InHand carried[2];
    for (int m = 0; m < 2; ++m) {
      const auto arm = m == 0 ? roman::ArmMode::kKinematic : roman::ArmMode::kDynamic;
      CAPTURE(roman::arm_mode_name(arm));
      roman::Config cfg;
      cfg.case_id = l.case_id;
      cfg.arm = arm;
      RomanEnv env(cfg, 1, exec);
      env.reset(31);
      const roman::LabIds& ids = env.indices();
      const int body = l.object == roman::kPVial   ? ids.vial_body
                       : l.object == roman::kPRack ? ids.rack_body
                                                   : ids.cover_body;
      const std::vector<int32_t> act(1, l.skill);
      float pos[comp::kNumPerceived][3];
      env.true_positions(0, pos);
      const float start_z = pos[l.object][2];
      bool lifted = false;
      for (int k = 0; k < 10 && !lifted; ++k) {
        env.step(act);
        env.true_positions(0, pos);
        lifted = env.grasp(0).object == body && pos[l.object][2] > start_z + 0.03f;
      }
      REQUIRE(lifted);
      physics::PhysicsWorlds& phys = env.physics();
      for (int j : ids.arm_joint) phys.set_joint_velocity_target(0, j, 0);
      for (int j : ids.finger_joint) phys.set_joint_velocity_target(0, j, 0);
      std::vector<comp::Pose> poses(static_cast<size_t>(phys.num_bodies()));
      phys.read_poses(0, poses.data());
      const InHand before =
          in_hand(poses[static_cast<size_t>(ids.hand_body)], poses[static_cast<size_t>(body)]);
      const float z0 = poses[static_cast<size_t>(body)].pos[2];
      const int steps = static_cast<int>(std::lround(3.0 / phys.dt()));
      float slip = 0, turn = 0;
      for (int k = 0; k < steps; ++k) {
        phys.step(0);
        phys.read_poses(0, poses.data());
        const InHand now =
            in_hand(poses[static_cast<size_t>(ids.hand_body)], poses[static_cast<size_t>(body)]);
        slip = std::max(slip, distance(now.p, before.p));
        turn = std::max(turn, angle_deg(now.q, before.q));
      }
      const float sink = z0 - poses[static_cast<size_t>(body)].pos[2];
      MESSAGE(std::string(roman::arm_mode_name(arm)), " skill ", l.skill, ": held 3 s, slip ",
              slip * 1000, " mm, turn ", turn, " deg, sink ", sink * 1000, " mm");
      CHECK(phys.grasp(0).object == body);
      CHECK(slip < 0.002f);
      CHECK(turn < 2.0f);
      CHECK(std::abs(sink) < 0.01f);  // the full arm's stopped motors sag 1-4 mm, the hand with it
      carried[m] = before;
    }
    MESSAGE("skill ", l.skill, ": kinematic against dynamic, place in hand ",
            distance(carried[0].p, carried[1].p) * 1000, " mm, orientation ",
            angle_deg(carried[0].q, carried[1].q), " deg");
    CHECK(distance(carried[0].p, carried[1].p) < 0.01f);
    CHECK(angle_deg(carried[0].q, carried[1].q) < 10.0f);
  }
}

TEST_CASE("--kinematic-stall false and --kinematic-weld false ablate the fast arm's shortcuts") {
  Executor exec(1);
  auto stopping = [](const RomanEnv& env) {
    int n = 0;
    for (const auto& l : env.lab().spec.multibodies[static_cast<size_t>(env.lab().panda)].links)
      n += l.stops_at_static ? 1 : 0;
    return n;
  };
  RomanEnv fast(roman::parse_config({}), 1, exec);
  CHECK(stopping(fast) == 6);  // the hand, two fingers and the forearm's last three links
  CHECK_FALSE(fast.lab().spec.kinematic_grasp_collides);
  RomanEnv no_stall(roman::parse_config({{"kinematic-stall", "false"}}), 1, exec);
  CHECK(stopping(no_stall) == 0);
  CHECK_FALSE(no_stall.lab().spec.kinematic_grasp_collides);
  RomanEnv no_weld(roman::parse_config({{"kinematic-weld", "false"}}), 1, exec);
  CHECK(stopping(no_weld) == 6);
  CHECK(no_weld.lab().spec.kinematic_grasp_collides);
}
