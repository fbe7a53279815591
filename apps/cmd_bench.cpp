// `ige bench TARGET`: throughput benches; each target registers in its own file.
#include "apps/command.hpp"

namespace ige::app {
namespace {
CommandRegistrar reg("bench", [](CLI::App& app) {
  auto* cmd = app.add_subcommand("bench", "Throughput benches (one JSON row per run)");
  cmd->require_subcommand(1);
  for (auto& t : bench_targets()) t.setup(*cmd);
});
}  // namespace
}  // namespace ige::app
