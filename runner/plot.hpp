#pragma once
/// The plotting scripts the figure-writing commands run (matplotlib through /usr/bin/python3).
#include <string>

namespace ige::app {

/// The path of scripts/NAME: `given` when not empty (UsageError naming --plot-script when it does
/// not exist), else scripts/NAME under the working directory or a folder above the executable.
std::string find_script(const std::string& name, const std::string& given);

/// Runs `python script out` and throws RuntimeFailure naming the command when it fails.
void run_plot(const std::string& python, const std::string& script, const std::string& out);

}  // namespace ige::app
