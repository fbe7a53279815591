#include "apps/plot_script.hpp"

#include <cstdlib>
#include <filesystem>
#include <vector>

#include "engine/error.hpp"

namespace ige::app {
namespace fs = std::filesystem;

std::string find_script(const std::string& name, const std::string& given) {
  if (!given.empty()) {
    if (!fs::exists(given)) throw UsageError("--plot-script: no such file '" + given + "'");
    return given;
  }
  std::vector<fs::path> cands{fs::path("scripts") / name};
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec)
    for (fs::path p = exe.parent_path(); !p.empty() && p != p.root_path(); p = p.parent_path())
      cands.push_back(p / "scripts" / name);
  for (auto& c : cands)
    if (fs::exists(c)) return c.string();
  throw UsageError("--plot-script: cannot find scripts/" + name + "; give its path");
}

void run_plot(const std::string& python, const std::string& script, const std::string& out) {
  std::string cmd = python + " '" + script + "' '" + out + "'";
  int rc = std::system(cmd.c_str());
  if (rc != 0)
    throw RuntimeFailure("plotting failed (" + cmd + "); the CSVs are in " + out +
                         "; is python3-matplotlib installed?");
}

}  // namespace ige::app
