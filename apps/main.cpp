// ige: the command line. Commands live in apps/cmd_*.cpp and register themselves.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "apps/command.hpp"
#include "apps/interrupt.hpp"
#include "engine/comm.hpp"
#include "engine/error.hpp"
#include "runner/version.hpp"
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

namespace {
std::string& program_name_value() {
  static std::string v = "ige";
  return v;
}
}  // namespace

const std::string& program_name() {
  return program_name_value();
}

void set_program_name(const char* argv0) {
  if (argv0 && *argv0) program_name_value() = argv0;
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
      flag.opt->type_name(f->type);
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

namespace {

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// The candidate nearest `word` (2 edits off, or a third of its letters up to 3), or "".
std::string nearest(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = std::min<size_t>(3, std::max<size_t>(2, word.size() / 3)) + 1;
  for (const auto& c : candidates) {
    const size_t d = edit_distance(word, c);
    if (d < best_d) best = c, best_d = d;
  }
  return best;
}

// The deepest subcommand of `app` the user gave.
const CLI::App* deepest(const CLI::App& app) {
  for (const CLI::App* sub : app.get_subcommands())
    if (sub->parsed()) return deepest(*sub);
  return &app;
}

// CLI11's message for an unexpected argument, with the nearest flag of the command it was given
// to ("--metod": did you mean --method?), or the nearest command for a mistyped one.
std::string explain(const CLI::App& app, const CLI::ParseError& e, int argc, char** argv) {
  std::string msg = e.what();
  const CLI::App* cmd = deepest(app);
  std::vector<std::string> commands;
  for (const CLI::App* sub : cmd->get_subcommands({})) commands.push_back(sub->get_name());
  // A first word that is no command ("ige trian").
  if (cmd == &app && argc > 1 && argv[1][0] != '-') {
    const std::string word = argv[1];
    const std::string n = nearest(word, commands);
    std::string all;
    for (const auto& c : commands) all += (all.empty() ? "" : ", ") + c;
    return "'" + word + "' is not an ige command" +
           (n.empty() ? "" : "; did you mean '" + n + "'?") + " (commands: " + all + ")";
  }
  std::vector<std::string> flags;
  for (const CLI::Option* o : cmd->get_options())
    for (const std::string& l : o->get_lnames()) flags.push_back("--" + l);
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--", 0) != 0) continue;
    const std::string name = a.substr(0, a.find('='));
    if (std::find(flags.begin(), flags.end(), name) != flags.end()) continue;
    if (msg.find(name) == std::string::npos) continue;
    const std::string n = nearest(name, flags);
    if (!n.empty()) return msg + "; did you mean " + n + "?";
  }
  return msg;
}

}  // namespace

}  // namespace ige::app

int main(int argc, char** argv) {
  using namespace ige::app;
  CLI::App app{
      "ige: batched RL with LLM-guided intrinsic exploration (IGE-LLMs) on DeepSea and the ROMAN "
      "lab.\nRun `ige COMMAND --help` for a command's flags."};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Help for every command");
  app.set_version_flag("--version", ige::run::version_line(), "The version and git commit");
  try {
    ige::Comm::init(&argc, &argv);  // MPI, when mpirun started this process
  } catch (const ige::UsageError& e) {
    std::fprintf(stderr, "ige: %s\n", e.what());
    return 2;
  }
  set_argv_scene(argc, argv);
  set_program_name(argc > 0 ? argv[0] : nullptr);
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
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const ExitWith& e) {
    return e.code;  // a signal stopped the command, which said so
  } catch (const CLI::ParseError& e) {
    return fail("", explain(app, e, argc, argv).c_str(), 2);
  } catch (const ige::UsageError& e) {
    return fail("", e.what(), 2);
  } catch (const ige::RuntimeFailure& e) {
    return fail("error: ", e.what(), 1);
  } catch (const std::exception& e) {
    return fail("error: ", e.what(), 1);
  }
  return 0;
}
