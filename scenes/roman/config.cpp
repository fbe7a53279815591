#include "scenes/roman/config.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "scenes/scene_flags.hpp"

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

namespace {

// Every ROMAN flag, once: its name, help, type, range, and the Config member it sets (whose
// initialiser is the default help shows, unless the row says how the default follows the arm).
const SceneFlagTable<Config>& table() {
  static const SceneFlagTable<Config> t = [] {
    SceneFlagTable<Config> f;
    f.integer("case", "task case 1 to 7", &Config::case_id, 1, 7);
    f.real("noise-cm",
           "the robustness test's noise: std of the Gaussian noise on the object positions of the "
           "gating network's observation, fresh every decision, 0 to 2 cm",
           &Config::noise_cm, 0.0, 2.0);
    f.real("skill-noise-cm",
           "std of the noise on what the skills perceive, 0 to 2 cm (ROMAN's 0.5)",
           &Config::skill_noise_cm, 0.0, 2.0);
    f.one_of("arm",
             "kinematic (the model of every ROMAN result: about 11x faster, physics at 400 Hz, "
             "joints integrated from the IK command; against dynamic: docs/results/roman.md Tables "
             "5-8c, as successful under exploration as dynamic at --physics-hz 2000) or "
             "dynamic (the full Bullet multibody, kept to validate the fast one)",
             "an arm model", &Config::arm,
             std::vector<std::pair<std::string, ArmMode>>{
                 {arm_mode_name(ArmMode::kKinematic), ArmMode::kKinematic},
                 {arm_mode_name(ArmMode::kDynamic), ArmMode::kDynamic}});
    f.one_of("perception", "camera (Embree ray casts) or truth (ground-truth rule)", "a back end",
             &Config::use_vision,
             std::vector<std::pair<std::string, bool>>{{"camera", true}, {"truth", false}});
    f.size("camera-px", "the camera's image, WIDTHxHEIGHT (visibility from 4 pixels at 160x120)",
           &Config::camera_width, &Config::camera_height, 8, 6, 1920, 1440);
    const std::string contacts = "static-contacts";
    f.add({contacts,
           "the drawer, door and button links collide with the table (their joints hold them "
           "clear of it), true|false",
           "true with --arm dynamic, false with --arm kinematic", "BOOL"},
          [contacts](Config& c, const std::string* text) {
            if (text) c.furniture_static_contacts = flag_bool(contacts, *text) ? 1 : 0;
          });
    f.integer("decision-steps", "physics steps per decision", &Config::decision_steps, 1, 100000,
              "the physics rate: one decision per simulated second");
    f.integer("physics-hz", "physics rate in Hz, 100 to 10000", &Config::physics_hz, 100, 10000,
              std::to_string(default_physics_hz(ArmMode::kDynamic)) + " with --arm dynamic, " +
                  std::to_string(default_physics_hz(ArmMode::kKinematic)) +
                  " with --arm kinematic");
    f.boolean("kinematic-stall",
              "--arm kinematic: the hand, fingers, forearm and a held body stop where they meet "
              "static furniture or push a jointed part past its stop, true|false (false: an "
              "ablation; they pass through the static furniture and shove jointed parts on)",
              &Config::kinematic_stall);
    f.boolean("kinematic-weld",
              "--arm kinematic: a held body does not collide with the fingers holding it (the "
              "welded grasp), true|false (false: an ablation; the pads' contacts fight the grasp)",
              &Config::kinematic_weld);
    f.boolean("dense-reward", "add the dense progress term, true|false", &Config::dense_reward);
    f.one_of("observation",
             "full (ROMAN's 41 values) or booleans (the 22 continuous ones, positions included, "
             "set to 0 and no gating noise: an ablation of what the noise axis tests)",
             "an observation", &Config::continuous_observation,
             std::vector<std::pair<std::string, bool>>{{"full", true}, {"booleans", false}});
    f.real("episode-s", "episode limit in simulated seconds", &Config::episode_s, 0.001, 1e6);
    f.path("urdf", "the Panda URDF", &Config::urdf, default_urdf_path, "the one in the repository");
    return f;
  }();
  return t;
}

}  // namespace

Config parse_config(const SceneArgs& args) {
  return table().parse(args);
}

std::vector<SceneFlag> scene_flags() {
  return table().flags();
}

// Revision 5 differs from 6 in more than defaults (what a reset keeps), as 2 from 3. Among 3-5:
// revision 4 is 5 with --arm dynamic written out where no --arm was given, 3 is 4 with
// --static-contacts true (the camera culling is exact, so nothing else differs). Runs of an
// earlier revision are evaluated in the fast model they were trained in unless the flags say
// otherwise: before 3 at 1000 Hz, before 4 with the furniture's table contacts.
SceneArgs args_of_revision(const std::string& revision, SceneArgs args) {
  // Before 5 the default arm was the dynamic one (a run of 5 or later keeps today's default).
  const bool before5 =
      revision.empty() || revision == "1" || revision == "2" || revision == "3" || revision == "4";
  if (before5 && !args.count("arm")) args["arm"] = "dynamic";
  auto arm = args.find("arm");
  if (arm == args.end() || arm->second != "kinematic") return args;
  const bool before3 = revision.empty() || revision == "1" || revision == "2";
  const bool before4 = before3 || revision == "3";
  if (before3 && !args.count("physics-hz")) args["physics-hz"] = "1000";
  if (before4 && !args.count("static-contacts")) args["static-contacts"] = "true";
  return args;
}

std::string case_variant(int case_id) {
  return "case" + std::to_string(case_id);
}

nlohmann::json resolved_fields(const Config& c) {
  return nlohmann::json{{"case", c.case_id},
                        {"noise_cm", c.noise_cm},
                        {"skill_noise_cm", c.skill_noise_cm},
                        {"arm", arm_mode_name(c.arm)},
                        {"perception", c.use_vision ? "camera" : "truth"},
                        {"observation", c.continuous_observation ? "full" : "booleans"}};
}

}  // namespace ige::roman
