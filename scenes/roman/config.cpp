#include "scenes/roman/config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "engine/error.hpp"

namespace ige::roman {

const char* arm_mode_name(ArmMode m) {
  return m == ArmMode::kKinematic ? "kinematic" : "dynamic";
}

int default_physics_hz(ArmMode arm) {
  return arm == ArmMode::kKinematic ? 400 : 1000;
}

Config Config::resolved() const {
  Config c = *this;
  if (c.physics_hz == 0) c.physics_hz = default_physics_hz(c.arm);
  if (c.furniture_static_contacts < 0)
    c.furniture_static_contacts = c.arm == ArmMode::kKinematic ? 0 : 1;
  if (c.decision_steps == 0) c.decision_steps = c.physics_hz;
  // The controller at 100 Hz and perception at 10 Hz of simulated time, whatever the physics rate.
  if (c.control_every == 0) c.control_every = std::max(1, c.physics_hz / 100);
  if (c.perceive_every == 0) c.perceive_every = std::max(1, c.physics_hz / 10);
  return c;
}

int Config::max_episode_steps() const {
  const Config c = resolved();
  double decisions = c.episode_s * c.physics_hz / c.decision_steps;
  return std::max(1, static_cast<int>(std::floor(decisions + 1e-9)));
}

std::string default_urdf_path() {
  return IGE_PANDA_URDF;
}

Config parse_config(const SceneArgs& args) {
  Config c;
  c.case_id = static_cast<int>(arg_int(args, "case", c.case_id, 1, 7));
  c.noise_cm = arg_double(args, "noise-cm", c.noise_cm, 0.0, 2.0);
  c.skill_noise_cm = arg_double(args, "skill-noise-cm", c.skill_noise_cm, 0.0, 2.0);
  c.decision_steps = static_cast<int>(arg_int(args, "decision-steps", 0, 1, 100000));
  c.physics_hz = static_cast<int>(arg_int(args, "physics-hz", 0, 100, 10000));
  c.dense_reward = arg_bool(args, "dense-reward", c.dense_reward);
  c.episode_s = arg_double(args, "episode-s", c.episode_s, 0.001, 1e6);
  c.urdf = arg_string(args, "urdf", default_urdf_path());
  const std::string arm = arg_string(args, "arm", arm_mode_name(c.arm));
  if (arm == "kinematic")
    c.arm = ArmMode::kKinematic;
  else if (arm == "dynamic")
    c.arm = ArmMode::kDynamic;
  else
    throw UsageError("--arm: '" + arm + "' is not an arm model; allowed: kinematic, dynamic");
  const std::string per = arg_string(args, "perception", c.use_vision ? "camera" : "truth");
  if (per != "camera" && per != "truth")
    throw UsageError("--perception: '" + per + "' is not a back end; allowed: camera, truth");
  c.use_vision = per == "camera";
  if (args.count("camera-px")) {
    const std::string& px = args.at("camera-px");
    int w = 0, h = 0;
    char tail = 0;
    if (std::sscanf(px.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < 8 || h < 6 || w > 1920 ||
        h > 1440)
      throw UsageError(
          "--camera-px: '" + px +
          "' is not an image size; give WIDTHxHEIGHT, 8x6 to 1920x1440 (e.g. 160x120)");
    c.camera_width = w;
    c.camera_height = h;
  }
  if (args.count("static-contacts"))
    c.furniture_static_contacts = arg_bool(args, "static-contacts", true) ? 1 : 0;
  return c;
}

}  // namespace ige::roman
