#include "runner/plot.hpp"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <vector>

#include "engine/error.hpp"

namespace ige::run {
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

void check_python(const std::string& python) {
  auto executable = [](const fs::path& p) {
    return fs::is_regular_file(p) && ::access(p.c_str(), X_OK) == 0;
  };
  if (python.find('/') != std::string::npos) {
    if (executable(python)) return;
  } else if (const char* path = std::getenv("PATH")) {
    std::string dirs = path;
    for (size_t b = 0, e; b <= dirs.size(); b = e + 1) {
      e = dirs.find(':', b);
      if (e == std::string::npos) e = dirs.size();
      if (e > b && executable(fs::path(dirs.substr(b, e - b)) / python)) return;
    }
  }
  throw UsageError("--python: '" + python +
                   "' is not an executable Python (the figures need /usr/bin/python3 with "
                   "python3-matplotlib)");
}

void run_plot(const std::string& python, const std::string& script, const std::string& out) {
  std::string cmd = python + " '" + script + "' '" + out + "'";
  int rc = std::system(cmd.c_str());
  if (rc != 0)
    throw RuntimeFailure("plotting failed (" + cmd + "); the CSVs are in " + out +
                         "; is python3-matplotlib installed?");
}

}  // namespace ige::run
