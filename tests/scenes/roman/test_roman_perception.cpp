// ROMAN's perception model (scenes/roman/perception.*): the anchors the skills aim at, the noise,
// and the random stream the camera back end keeps. Vision only says what its camera sees; where
// an object is perceived is this scene's.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "engine/executor.hpp"
#include "scenes/roman/perception.hpp"
#include "scenes/roman/roman_env.hpp"

using namespace ige;
using roman::Backend;
using roman::Perceiver;

TEST_CASE("perception: an anchor's offset turns with its body") {
  roman::Anchor anchors[comp::kNumPerceived];
  comp::Pose poses[2];
  // Body 1 at (0, -0.8, 1), turned 30 degrees about z; every anchor on it, offset 0.25 m along
  // its x (the first at its origin).
  const Eigen::Quaternionf q(Eigen::AngleAxisf(0.5235988f, Eigen::Vector3f::UnitZ()));
  poses[1].pos[0] = 0, poses[1].pos[1] = -0.8f, poses[1].pos[2] = 1.0f;
  poses[1].quat[0] = q.x(), poses[1].quat[1] = q.y(), poses[1].quat[2] = q.z(),
  poses[1].quat[3] = q.w();
  for (int o = 0; o < comp::kNumPerceived; ++o)
    anchors[o] = roman::Anchor{1, {o == 0 ? 0.0f : 0.25f, 0, 0}};
  float out[comp::kNumPerceived][3];
  roman::anchor_positions(anchors, poses, out);
  CHECK(out[0][0] == 0.0f);
  CHECK(out[0][1] == -0.8f);
  CHECK(out[0][2] == 1.0f);
  for (int o = 1; o < comp::kNumPerceived; ++o) {
    CHECK(out[o][0] == doctest::Approx(0.25 * std::cos(0.5235988)));
    CHECK(out[o][1] == doctest::Approx(-0.8 + 0.25 * std::sin(0.5235988)));
    CHECK(out[o][2] == doctest::Approx(1.0));
  }
}

TEST_CASE("perception: zero noise perceives the true anchors; a camera frame draws 18 normals") {
  // The camera back end's frame draws 3 normals per perceived object and drops them: the
  // stream ROMAN revision 6 was recorded with (vision used to draw them for its own noise).
  // The ground-truth back end draws nothing; with the skills' noise at 0 neither draws more.
  Executor exec(1);
  roman::Config cfg;
  cfg.arm = roman::ArmMode::kKinematic;
  roman::RomanEnv env(cfg, 1, exec);
  env.reset(4);
  float truth[comp::kNumPerceived][3];
  env.true_positions(0, truth);
  for (Backend backend : {Backend::kCamera, Backend::kTruth}) {
    CAPTURE(static_cast<int>(backend));
    Perceiver p(env.indices(), *env.capability<SceneGeometry>(), 1, backend, 0.0, 160, 120);
    comp::Perception per;
    comp::CameraView view;
    Pcg32 rng = Pcg32::from(9, 0), ref = rng;
    p.reset(0, env.body_poses(0).data(), env.joint_states(0).data(), per, view, rng);
    const int draws = backend == Backend::kCamera ? 3 * comp::kNumPerceived : 0;
    for (int k = 0; k < draws; ++k) (void)ref.normal();
    CHECK(rng.next_u32() == ref.next_u32());
    // A perception update without a frame draws nothing at zero noise.
    Pcg32 before = rng;
    p.update(0, false, env.body_poses(0).data(), env.joint_states(0).data(), -1, per, view, rng);
    CHECK(rng.next_u32() == before.next_u32());
    uint8_t rule[comp::kNumPerceived];
    env.true_visibility(0, rule);
    int seen = 0;
    for (int o = 0; o < comp::kNumPerceived; ++o) {
      CAPTURE(o);
      seen += per.visible[o];
      if (backend == Backend::kTruth) CHECK(per.visible[o] == rule[o]);
      for (int i = 0; i < 3; ++i) CHECK(per.pos[o][i] == truth[o][i]);
    }
    CHECK(seen >= 2);  // case 7 shuts the vial, the cover and the rack away; the handles show
    CHECK(view.frames == 1u);
  }
}
