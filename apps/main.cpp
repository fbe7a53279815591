// ige: the command line. Commands live in apps/cmd_*.cpp and register themselves.
#include <algorithm>
#include <cstdio>
#include <exception>

#include "apps/command.hpp"
#include "engine/comm.hpp"
#include "engine/error.hpp"
#include "scenes/registry.hpp"

namespace ige::app {

std::vector<Registration>& commands() {
  static std::vector<Registration> v;
  return v;
}
std::vector<Registration>& bench_targets() {
  static std::vector<Registration> v;
  return v;
}

namespace {
std::string& argv_scene_value() {
  static std::string v;
  return v;
}
}  // namespace

const std::string& argv_scene() {
  return argv_scene_value();
}

void set_argv_scene(int argc, char** argv) {
  std::string& v = argv_scene_value();
  v.clear();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--scene" && i + 1 < argc) v = argv[i + 1];
    if (a.rfind("--scene=", 0) == 0) v = a.substr(8);
  }
}

void SceneFlags::add_to(CLI::App* cmd, const std::string& default_scene,
                        const std::vector<std::string>& leave_out) {
  auto left_out = [&](const std::string& name) {
    return std::find(leave_out.begin(), leave_out.end(), name) != leave_out.end();
  };
  const std::vector<std::string> names = scene_names();
  scene_ = default_scene.empty() ? (names.empty() ? "" : names.front()) : default_scene;
  help_scene_ = find_scene(argv_scene()) ? argv_scene() : scene_;
  scene_opt_ = nullptr;
  if (!left_out("scene")) {
    std::string allowed;
    for (const auto& n : names) allowed += (allowed.empty() ? "" : " or ") + n;
    scene_opt_ = cmd->add_option("--scene", scene_, "Scene: " + allowed)->capture_default_str();
  }
  // The help scene's flags first, then each other scene's that it lacks, in their own group.
  std::vector<const SceneInfo*> order;
  if (const SceneInfo* h = find_scene(help_scene_)) order.push_back(h);
  for (const SceneInfo* s : scenes())
    if (s->name != help_scene_) order.push_back(s);
  flags_.clear();
  for (const SceneInfo* s : order)
    for (const SceneFlag& f : s->flags) {
      bool added = left_out(f.name);
      for (const auto& g : flags_) added = added || g.name == f.name;
      if (!added) flags_.push_back(Flag{f.name, "", nullptr});
    }
  for (auto& flag : flags_) {
    for (const SceneInfo* s : order) {
      const SceneFlag* f = nullptr;
      for (const SceneFlag& g : s->flags)
        if (g.name == flag.name) f = &g;
      if (!f) continue;
      flag.opt = cmd->add_option("--" + flag.name, flag.value,
                                 f->help + " (default " + f->default_value + ")");
      flag.opt->group(s->name == help_scene_ ? "Scene flags (--scene " + s->name + ")"
                                             : "Flags of --scene " + s->name);
      break;
    }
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
  try {
    ige::Comm::init(&argc, &argv);  // MPI, when mpirun started this process
  } catch (const ige::UsageError& e) {
    std::fprintf(stderr, "ige: %s\n", e.what());
    return 2;
  }
  set_argv_scene(argc, argv);
  for (auto& c : commands()) c.setup(app);
  // Under mpirun a failure on one rank ends them all (the others would wait for it); the
  // message says which rank.
  auto fail = [](const char* kind, const char* what, int code) {
    ige::Comm& w = ige::Comm::world();
    if (w.size() > 1)
      std::fprintf(stderr, "ige (rank %d of %d): %s%s\n", w.rank(), w.size(), kind, what);
    else
      std::fprintf(stderr, "ige: %s%s\n", kind, what);
    std::fflush(stderr);
    ige::Comm::abort_all(code);
    return code;
  };
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return fail("", e.what(), 2);
  } catch (const ige::UsageError& e) {
    return fail("", e.what(), 2);
  } catch (const ige::RuntimeFailure& e) {
    return fail("error: ", e.what(), 1);
  } catch (const std::exception& e) {
    return fail("error: ", e.what(), 1);
  }
  return 0;
}
