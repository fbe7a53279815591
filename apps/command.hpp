#pragma once
/// How `ige` commands plug in: each apps/cmd_*.cpp registers a setup function that adds its
/// CLI11 subcommand (and its callback) to the app. `ige bench X` targets register the same way
/// under `bench`. Errors: throw ige::UsageError (exit 2, one line) or ige::RuntimeFailure (exit 1).
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "scenes/scene_args.hpp"

namespace ige::app {

using Setup = std::function<void(CLI::App& parent)>;

struct Registration {
  std::string name;
  Setup setup;
};

std::vector<Registration>& commands();
std::vector<Registration>& bench_targets();

struct CommandRegistrar {
  CommandRegistrar(std::string name, Setup setup) {
    commands().push_back({std::move(name), std::move(setup)});
  }
};
struct BenchRegistrar {
  BenchRegistrar(std::string name, Setup setup) {
    bench_targets().push_back({std::move(name), std::move(setup)});
  }
};

/// The --scene value on the command line, found before parsing (main), so that help shows that
/// scene's flags and defaults; "" when none was given.
const std::string& argv_scene();
void set_argv_scene(int argc, char** argv);

/// The scene flags every scene-taking command shares: --scene and every registered scene's flags
/// (scenes/registry.hpp), with help and defaults from each scene's SceneInfo. Only flags the user
/// gave reach the scene, which applies its own defaults and refuses another scene's flags.
class SceneFlags {
 public:
  /// Adds the flags to `cmd`; `default_scene` is --scene's default (the first registered scene
  /// when empty). Flags named in `leave_out` (without dashes, "scene" included) are not added,
  /// for a command that has its own. Help lists the help scene's flags first (the --scene of the
  /// command line, else the default), the other scenes' in their own groups.
  void add_to(CLI::App* cmd, const std::string& default_scene = "",
              const std::vector<std::string>& leave_out = {});
  const std::string& scene() const { return scene_; }
  /// The scene the help text and the shown defaults are about.
  const std::string& help_scene() const { return help_scene_; }
  /// Whether the user gave --scene.
  bool scene_given() const { return scene_opt_ && scene_opt_->count() > 0; }
  /// The given scene flags by name without dashes.
  SceneArgs args() const;

 private:
  std::string scene_, help_scene_;
  CLI::Option* scene_opt_ = nullptr;
  struct Flag {
    std::string name;
    std::string value;
    CLI::Option* opt = nullptr;
  };
  std::vector<Flag> flags_;
};

/// How the user started this program (argv[0], e.g. "build/ige"), for commands a message tells
/// them to run.
const std::string& program_name();
void set_program_name(const char* argv0);

/// Prints one JSON value on its own line on stdout and flushes (one row per record).
void print_json_line(const std::string& json);

}  // namespace ige::app
