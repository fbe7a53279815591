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

/// The scene flags every scene-taking command shares (--scene, --variant, --size, --case ...).
/// Only flags the user gave reach the scene, so each scene applies its own defaults.
class SceneFlags {
 public:
  /// Adds the flags to `cmd`; `default_scene` is --scene's default. Flags named in `leave_out`
  /// (without dashes, "scene" included) are not added, for a command that has its own.
  void add_to(CLI::App* cmd, const std::string& default_scene = "deepsea",
              const std::vector<std::string>& leave_out = {});
  const std::string& scene() const { return scene_; }
  /// Whether the user gave --scene.
  bool scene_given() const { return scene_opt_ && scene_opt_->count() > 0; }
  /// The given scene flags by name without dashes.
  SceneArgs args() const;

 private:
  std::string scene_;
  CLI::Option* scene_opt_ = nullptr;
  struct Flag {
    std::string name;
    std::string value;
    CLI::Option* opt = nullptr;
  };
  std::vector<Flag> flags_;
};

/// Prints one JSON value on its own line on stdout and flushes (one row per record).
void print_json_line(const std::string& json);

}  // namespace ige::app
