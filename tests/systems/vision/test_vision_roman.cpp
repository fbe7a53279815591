// Vision on the ROMAN lab: what the camera sees at the start of every task case agrees with the
// scene's own ground truth (the vial shut in the drawer, the rack behind the cabinet door ...).
// The ground truth knows enclosures but not the arm, which can stand between the camera and an
// object; so the check is exact on the scene without the robot's shapes, and with the robot
// vision may only lose objects, never see one the ground truth calls hidden.
#include <string>
#include <vector>

#include "engine/executor.hpp"
#include "scenes/registry.hpp"
#include "scenes/roman/perception.hpp"
#include "scenes/roman/roman_env.hpp"
#include "systems/vision/vision.hpp"
#include "tests/common/helpers.hpp"

namespace {

// The scene's shapes less the robot's.
class WithoutRobot : public ige::SceneGeometry {
 public:
  explicit WithoutRobot(const ige::SceneGeometry& base) : base_(base) {}
  void shapes(int env, std::vector<ige::ShapeInstance>& out) const override {
    base_.shapes(env, out);
    std::erase_if(out, [](const ige::ShapeInstance& s) {
      return s.category == ige::ShapeInstance::Category::kActor;
    });
  }
  std::vector<std::string> object_names() const override { return base_.object_names(); }

 private:
  const ige::SceneGeometry& base_;
};

}  // namespace

TEST_CASE("vision on the ROMAN lab: visibility matches the scene's ground truth in cases 1-7") {
  const int envs = 3;  // three randomised hand starts per case
  for (int case_id = 1; case_id <= 7; ++case_id) {
    CAPTURE(case_id);
    ige::Executor exec(1);
    ige::roman::Config cfg;
    cfg.case_id = case_id;
    ige::roman::RomanEnv env(cfg, envs, exec);
    env.reset(11);
    ige::vision::VisionConfig vc;
    vc.camera = ige::roman::robot_camera();
    for (int k = 0; k < ige::comp::kNumPerceived; ++k)
      vc.tracked.emplace_back(ige::roman::perceived_name(k));
    ige::vision::VisionSystem vis(*env.capability<ige::SceneGeometry>(), envs, vc);
    WithoutRobot bare_geometry(*env.capability<ige::SceneGeometry>());
    ige::vision::VisionSystem bare(bare_geometry, envs, vc);
    vis.update(0, envs);
    bare.update(0, envs);
    int seen = 0;
    for (int e = 0; e < envs; ++e) {
      uint8_t truth[ige::comp::kNumPerceived];
      env.true_visibility(e, truth);
      for (int k = 0; k < ige::comp::kNumPerceived; ++k) {
        CAPTURE(e);
        CAPTURE(std::string(ige::roman::perceived_name(k)));
        const uint16_t obj = vis.tracked()[static_cast<size_t>(k)];
        CHECK(bare.visible(e, obj) == (truth[k] != 0));
        if (!truth[k]) CHECK_FALSE(vis.visible(e, obj));
        seen += vis.visible(e, obj);
      }
    }
    CHECK(seen >= envs * 3);  // the arm hides a few things, not most
    if (case_id == 7) {       // everything shut: not one pixel of the vial, the cover or the rack
      for (const char* hidden : {"vial", "box_cover", "rack"})
        for (int e = 0; e < envs; ++e) CHECK(vis.pixel_count(e, vis.object_id(hidden)) == 0);
    }
  }
}

TEST_CASE("vision on the ROMAN lab: tracked_pixels_only sees what the whole image sees") {
  // Along oracle episodes of case 7 (the arm moving across the scene), after every decision.
  const int envs = 2;
  ige::Executor exec(1);
  ige::roman::Config cfg;
  cfg.arm = ige::roman::ArmMode::kKinematic;
  ige::roman::RomanEnv env(cfg, envs, exec);
  env.reset(3);
  ige::vision::VisionConfig vc;
  vc.camera = ige::roman::robot_camera();
  vc.store_images = false;
  for (int k = 0; k < ige::comp::kNumPerceived; ++k)
    vc.tracked.emplace_back(ige::roman::perceived_name(k));
  ige::vision::VisionSystem whole(*env.capability<ige::SceneGeometry>(), envs, vc);
  vc.tracked_pixels_only = true;
  ige::vision::VisionSystem part(*env.capability<ige::SceneGeometry>(), envs, vc);
  const auto& info = ige::scene_info("roman");
  std::vector<int32_t> actions(envs);
  for (int t = 0; t < 12; ++t) {
    whole.update(0, envs);
    part.update(0, envs);
    for (int e = 0; e < envs; ++e)
      for (uint16_t obj : whole.tracked()) {
        CAPTURE(t);
        CAPTURE(e);
        CAPTURE(obj);
        CHECK(part.pixel_count(e, obj) == whole.pixel_count(e, obj));
      }
    for (int e = 0; e < envs; ++e) actions[static_cast<size_t>(e)] = info.oracle(env, e);
    env.step(actions);
  }
  CHECK(part.rays_cast() < whole.rays_cast() / 2);
}
