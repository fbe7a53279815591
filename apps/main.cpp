// ige: the command line. Commands live in apps/cmd_*.cpp and register themselves.
#include <algorithm>
#include <cstdio>
#include <exception>

#include "apps/command.hpp"
#include "engine/error.hpp"

namespace ige::app {

std::vector<Registration>& commands() {
  static std::vector<Registration> v;
  return v;
}
std::vector<Registration>& bench_targets() {
  static std::vector<Registration> v;
  return v;
}

void SceneFlags::add_to(CLI::App* cmd, const std::string& default_scene,
                        const std::vector<std::string>& leave_out) {
  auto left_out = [&](const std::string& name) {
    return std::find(leave_out.begin(), leave_out.end(), name) != leave_out.end();
  };
  scene_ = default_scene;
  scene_opt_ = nullptr;
  if (!left_out("scene"))
    scene_opt_ =
        cmd->add_option("--scene", scene_, "Scene: deepsea or roman")->capture_default_str();
  // name, help. Scenes validate the values themselves and name the flag in their errors.
  static const std::pair<const char*, const char*> kFlags[] = {
      {"variant", "deepsea: bsuite or paper (default paper)"},
      {"size", "deepsea: grid size N, 1 to 4096 (default 8)"},
      {"randomize-actions",
       "deepsea bsuite: per-cell random action mapping, true|false (default true)"},
      {"mapping-seed", "deepsea bsuite: seed of the action mapping (default 0)"},
      {"stochastic", "deepsea bsuite: the windy version, true|false (default false)"},
      {"max-steps", "time limit in steps that sets truncated (default: none)"},
      {"case", "roman: task case 1 to 7 (default 7)"},
      {"noise-cm",
       "roman: the robustness test's noise: std of the Gaussian noise on the object positions of "
       "the gating network's observation, fresh every decision, 0 to 2 cm (default 0)"},
      {"skill-noise-cm",
       "roman: std of the noise on what the skills perceive, 0 to 2 cm (default 0.5, ROMAN's)"},
      {"arm",
       "roman: dynamic (the full Bullet multibody, default) or kinematic (about 4x faster; "
       "stiff joints integrated from the IK command, validated against dynamic in the README)"},
      {"perception", "roman: camera (Embree ray casts, default) or truth (ground-truth rule)"},
      {"decision-steps", "roman: physics steps per decision (default 1000)"},
      {"physics-hz", "roman: physics rate in Hz (default 1000)"},
      {"dense-reward", "roman: add the dense progress term, true|false (default false)"},
      {"episode-s", "roman: episode limit in simulated seconds (default 240)"},
      {"urdf", "roman: the Panda URDF (default: the one in the repository)"},
  };
  flags_.clear();
  flags_.reserve(std::size(kFlags));
  for (const auto& [name, help] : kFlags)
    if (!left_out(name)) flags_.push_back(Flag{name, "", nullptr});
  for (auto& f : flags_) {
    const char* help = "";
    for (const auto& [n, h] : kFlags)
      if (f.name == n) help = h;
    f.opt = cmd->add_option("--" + f.name, f.value, help);
  }
}

SceneArgs SceneFlags::args() const {
  SceneArgs a;
  for (const auto& f : flags_)
    if (f.opt && f.opt->count() > 0) a[f.name] = f.value;
  return a;
}

void print_json_line(const std::string& json) {
  std::fwrite(json.data(), 1, json.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

}  // namespace ige::app

int main(int argc, char** argv) {
  using namespace ige::app;
  CLI::App app{
      "ige: batched RL with LLM-guided intrinsic exploration (IGE-LLMs) on DeepSea and the ROMAN "
      "lab.\nRun `ige COMMAND --help` for a command's flags."};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Help for every command");
  for (auto& c : commands()) c.setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "ige: %s\n", e.what());
    return 2;
  } catch (const ige::UsageError& e) {
    std::fprintf(stderr, "ige: %s\n", e.what());
    return 2;
  } catch (const ige::RuntimeFailure& e) {
    std::fprintf(stderr, "ige: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ige: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
