#include <doctest/doctest.h>
#include <cstdio>
#include <cstdlib>
#include "scenes/roman/roman_env.hpp"
#include "systems/physics/physics.hpp"

using namespace ige;
TEST_CASE("debug roman" * doctest::skip(std::getenv("ROMAN_DEBUG") == nullptr)) {
  Executor exec(1);
  roman::Config cfg;
  if (std::getenv("ROMAN_DS")) cfg.decision_steps = std::atoi(std::getenv("ROMAN_DS"));
  cfg.case_id = std::atoi(std::getenv("ROMAN_CASE") ? std::getenv("ROMAN_CASE") : "1");
  roman::RomanEnv env(cfg, 1, exec);
  env.reset(std::atoi(std::getenv("ROMAN_SEED") ? std::getenv("ROMAN_SEED") : "0"));
  const char* acts = std::getenv("ROMAN_ACTIONS");
  std::vector<int> a;
  if (acts)
    for (const char* p = acts; *p; ++p)
      if (*p >= '0' && *p <= '9') a.push_back(*p - '0');
  bool oracle = a.empty();
  for (int t = 0; t < (oracle ? 120 : (int)a.size()); ++t) {
    int32_t act = oracle ? roman::oracle_action(env.oi(0)) : a[t];
    env.step(std::span<const int32_t>(&act, 1));
    const auto& h = env.hand(0);
    const auto& s = env.skill(0);
    const auto& o = env.oi_after_step(0);
    auto poses = env.body_poses(0);
    int rack = env.physics().rigid_body_index(env.lab().rack_rb);
    int vial = env.physics().rigid_body_index(env.lab().vial_rb);
    int cover = env.physics().rigid_body_index(env.lab().cover_rb);
    std::printf(
        "t=%d act=%d phase=%d/%d hand=(%.3f %.3f %.3f) tgt=(%.3f %.3f %.3f) held=%d dq=%.3f "
        "door=%.3f btn=%.4f oi=%d%d%d%d%d%d%d h%d r=%.0f term=%d\n  rack=(%.3f %.3f %.3f) "
        "vial=(%.3f %.3f %.3f) cover=(%.3f %.3f %.3f) ff=%.1f %.1f\n",
        t + 1, act, s.phase, s.num_phases, h.pos[0], h.pos[1], h.pos[2],
        s.target[std::min(s.phase, std::max(0, s.num_phases - 1))][0],
        s.target[std::min(s.phase, std::max(0, s.num_phases - 1))][1],
        s.target[std::min(s.phase, std::max(0, s.num_phases - 1))][2],
        env.physics().attached_body(0), env.drawer_q(0), env.door_q(0), env.button_q(0),
        o.drawer_open, o.cover_removed, o.door_open, o.rack_placed, o.vial_in_rack,
        o.rack_on_conveyor, o.button_pressed, o.home, env.rewards()[0], env.terminated()[0],
        poses[rack].pos[0], poses[rack].pos[1], poses[rack].pos[2], poses[vial].pos[0],
        poses[vial].pos[1], poses[vial].pos[2], poses[cover].pos[0], poses[cover].pos[1],
        poses[cover].pos[2], h.finger_force[0], h.finger_force[1]);
    if (std::getenv("ROMAN_LINKS"))
      for (int b = 0; b < env.physics().num_bodies(); ++b)
        std::printf("   body %d (%.3f %.3f %.3f)\n", b, poses[b].pos[0], poses[b].pos[1],
                    poses[b].pos[2]);
    if (env.terminated()[0]) break;
  }
}
#include <chrono>
TEST_CASE("debug roman timing" * doctest::skip(std::getenv("ROMAN_TIME") == nullptr)) {
  Executor exec(1);
  roman::Config cfg;
  cfg.case_id = 7;
  roman::RomanEnv env(cfg, 1, exec);
  env.reset(0);
  auto t0 = std::chrono::steady_clock::now();
  env.raw_physics_steps(2000);
  auto t1 = std::chrono::steady_clock::now();
  int32_t a = 0;
  env.step(std::span<const int32_t>(&a, 1));
  env.step(std::span<const int32_t>(&a, 1));
  auto t2 = std::chrono::steady_clock::now();
  std::printf("raw %.1f us/step, env %.1f us/step\n",
              std::chrono::duration<double>(t1 - t0).count() / 2000 * 1e6,
              std::chrono::duration<double>(t2 - t1).count() / 2000 * 1e6);
}
TEST_CASE("debug physics timing" * doctest::skip(std::getenv("ROMAN_PTIME") == nullptr)) {
  auto lab = roman::build_lab(physics::load_urdf(roman::default_urdf_path()));
  for (int variant = 0; variant < 6; ++variant) {
    auto spec = lab.spec;
    const char* what = "full";
    if (variant == 1) {
      spec.solver_iterations = 10;
      what = "iter10";
    }
    if (variant == 2) {
      spec.multibodies.resize(1);
      what = "panda only";
    }
    if (variant == 3) {
      spec.bodies.clear();
      spec.multibodies.resize(1);
      what = "panda, no rigid";
    }
    if (variant == 4) {
      spec.multibodies.erase(spec.multibodies.begin());
      what = "no panda";
    }
    if (variant == 5) {
      for (auto& l : spec.multibodies[0].links) l.shapes.clear();
      spec.multibodies[0].base_shapes.clear();
      what = "panda no shapes";
    }
    physics::PhysicsWorlds w(spec, 1);
    w.raw_step(0, 3000);
    auto t0 = std::chrono::steady_clock::now();
    w.raw_step(0, 2000);
    auto t1 = std::chrono::steady_clock::now();
    std::printf("%s: %.1f us/step\n", what,
                std::chrono::duration<double>(t1 - t0).count() / 2000 * 1e6);
  }
}
TEST_CASE("debug roman multi" * doctest::skip(std::getenv("ROMAN_MULTI") == nullptr)) {
  Executor exec(2);
  roman::Config cfg;
  cfg.case_id = std::atoi(std::getenv("ROMAN_CASE") ? std::getenv("ROMAN_CASE") : "7");
  const int n = std::atoi(std::getenv("ROMAN_MULTI"));
  const int maxd = std::getenv("ROMAN_MAXD") ? std::atoi(std::getenv("ROMAN_MAXD")) : 70;
  roman::RomanEnv env(cfg, n, exec);
  env.reset(std::getenv("ROMAN_SEED") ? std::atoi(std::getenv("ROMAN_SEED")) : 0);
  std::vector<int> done(n, 0);
  std::vector<std::string> trace(n);
  std::vector<int32_t> act(n);
  for (int t = 0; t < maxd; ++t) {
    for (int i = 0; i < n; ++i) act[i] = roman::oracle_action(env.oi(i));
    env.step(act);
    for (int i = 0; i < n; ++i) {
      if (done[i]) continue;
      trace[i] += std::to_string(act[i]);
      if (env.terminated()[i]) done[i] = t + 1;
    }
  }
  for (int i = 0; i < n; ++i) {
    const auto& o = env.oi(i);
    auto poses = env.body_poses(i);
    int rack = env.physics().rigid_body_index(env.lab().rack_rb);
    int vial = env.physics().rigid_body_index(env.lab().vial_rb);
    const auto& h = env.hand(i);
    const auto& sk = env.skill(i);
    std::printf(
        "   rack=(%.3f %.3f %.3f q %.2f %.2f %.2f %.2f) vial=(%.3f %.3f %.3f) hand=(%.3f %.3f "
        "%.3f) phase %d/%d start (%.2f %.2f %.2f)\n",
        poses[rack].pos[0], poses[rack].pos[1], poses[rack].pos[2], poses[rack].quat[0],
        poses[rack].quat[1], poses[rack].quat[2], poses[rack].quat[3], poses[vial].pos[0],
        poses[vial].pos[1], poses[vial].pos[2], h.pos[0], h.pos[1], h.pos[2], sk.phase,
        sk.num_phases, h.start[0], h.start[1], h.start[2]);
    std::printf("env %d: %s %s oi=%d%d%d%d%d%d%d\n", i,
                done[i] ? ("OK at " + std::to_string(done[i])).c_str() : "FAIL", trace[i].c_str(),
                o.drawer_open, o.cover_removed, o.door_open, o.rack_placed, o.vial_in_rack,
                o.rack_on_conveyor, o.button_pressed);
  }
}
