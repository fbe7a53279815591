#pragma once
/// The flags of `ige train` (also `ige experiment`, `ige bench train` and `ige llm prefill`)
/// bound to a run request (runner/spec.hpp): the scene's flags, one per trainers/config.hpp
/// ConfigField that has a flag (its help, its default for the help scene), and --method,
/// --lambda, --llm-cot, --config, --out, --quiet. Resolving is the run library's.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "apps/command.hpp"
#include "runner/spec.hpp"

namespace ige::app {

struct TrainFlags {
  SceneFlags scene;
  std::string method, config_file, out;
  double lambda = 0;
  bool llm_cot = false, quiet = false;
  CLI::App* cmd = nullptr;

  /// Adds the flags; `with_out` adds --out (not for the bench) with `out_help` (default: a
  /// training run's folder). `llm_only`: only the scene's, the rater's (llm-*), --seed and
  /// --threads (ige llm prefill, which trains nothing).
  void add_to(CLI::App* c, bool with_out = true, const std::string& out_help = "",
              bool llm_only = false);
  /// Whether the user gave --name.
  bool given(const std::string& name) const;
  /// The value given for a config field's flag, or "" when not given.
  std::string value(const std::string& name) const;
  /// What the flags ask for.
  run::RunRequest request() const;
  /// run::resolve_config(request()).
  train::TrainConfig resolve() const { return run::resolve_config(request()); }

 private:
  // Each config field's flag value as given (CLI11 binds strings; the run library converts them
  // to the field's type), in config_fields() order.
  std::vector<std::string> values_;
};

}  // namespace ige::app
