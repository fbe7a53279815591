#pragma once
/// The plotting scripts the figure-writing commands run (matplotlib through /usr/bin/python3).
#include <string>

namespace ige::run {

/// The path of scripts/NAME: `given` when not empty (UsageError naming --plot-script when it does
/// not exist), else scripts/NAME under the working directory or a folder above the executable.
std::string find_script(const std::string& name, const std::string& given);

/// Throws UsageError naming --python unless `python` is an executable file (a path, or a name
/// found on PATH): checked before a grid's first run, not after its last.
void check_python(const std::string& python);

/// Runs `python script out` and throws RuntimeFailure naming the command when it fails.
void run_plot(const std::string& python, const std::string& script, const std::string& out);

}  // namespace ige::run
