// `ige experiment`: a grid of training runs (methods x sizes x lambdas x seeds; roman: methods x
// lambdas x seeds of one case) and the paper's figures as PNG (matplotlib via /usr/bin/python3
// and scripts/plot_experiment.py), with the CSV behind each figure. A run whose folder holds a
// completed summary of the same config is kept, so a killed experiment resumes.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "apps/cmd_train_run.hpp"
#include "apps/plot_script.hpp"
#include "engine/error.hpp"
#include "scenes/registry.hpp"

namespace ige::app {
namespace {
namespace fs = std::filesystem;

struct ExperimentOptions {
  TrainFlags train;
  std::string methods = "rl,ige", sizes = "8", lambdas, plot_script, python = "/usr/bin/python3";
  int seeds = 2;
};

std::vector<std::string> split(const std::string& s, const std::string& flag) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string x;
  while (std::getline(in, x, ','))
    if (!x.empty()) out.push_back(x);
  if (out.empty()) throw UsageError(flag + ": give a comma-separated list");
  return out;
}

// The run in `dir` finished with exactly this config (scene, its flags, policy, training).
bool finished(const fs::path& dir, const RunOptions& r) {
  std::ifstream sf(dir / "summary.json"), cf(dir / "config.json");
  if (!sf || !cf) return false;
  nlohmann::json s = nlohmann::json::parse(sf, nullptr, false);
  nlohmann::json c = nlohmann::json::parse(cf, nullptr, false);
  if (s.is_discarded() || c.is_discarded() || !s.value("completed", false)) return false;
  // The thread count is not part of what a run computes (same seed, same numbers with any
  // count): a run finished with another --threads is kept.
  nlohmann::json had, want = train::to_json(r.config);
  try {
    had = train::upgrade_run_config(c.value("train", nlohmann::json::object()));
  } catch (const UsageError&) {
    return false;  // a config this build cannot read: train it again
  }
  had.erase("threads");
  want.erase("threads");
  return c.value("scene", "") == r.scene && c.value("scene_args", nlohmann::json()) == r.args &&
         c.value("policy", "") == (r.policy.empty() ? "ppo" : r.policy) && had == want;
}

void run(ExperimentOptions& o) {
  auto methods = split(o.methods, "--methods");
  // A scene with a --size flag (DeepSea) has one panel per grid size; one without (ROMAN) has one
  // panel, named by its --case when it has one.
  const SceneInfo& info = scene_info(o.train.scene.scene());
  const bool sized = info.has_flag("size");
  if (!sized && o.train.given("sizes"))
    throw UsageError("--sizes: --scene " + info.name + " has no grid sizes" +
                     (info.has_flag("case") ? "; it trains one --case" : ""));
  auto panel = [&] {
    if (!info.has_flag("case")) return info.name;
    const SceneArgs a = o.train.scene.args();
    if (a.count("case")) return "case" + a.at("case");
    for (const auto& f : info.flags)
      if (f.name == "case") return "case" + f.default_value;
    return info.name;
  };
  auto sizes = sized ? split(o.sizes, "--sizes") : std::vector<std::string>{panel()};
  std::vector<std::string> lambdas =
      o.lambdas.empty() ? std::vector<std::string>{""} : split(o.lambdas, "--lambdas");
  if (o.seeds < 1) throw UsageError("--seeds: must be >= 1");
  for (auto& s : sizes)
    if (sized && s.find_first_not_of("0123456789") != std::string::npos)
      throw UsageError("--sizes: '" + s + "' is not a grid size");
  for (auto& l : lambdas)
    if (!l.empty()) {
      char* end = nullptr;
      double v = std::strtod(l.c_str(), &end);
      if (*end || !(v >= 0)) throw UsageError("--lambdas: '" + l + "' is not a lambda >= 0");
    }
  const std::string script = find_script("plot_experiment.py", o.plot_script);
  const std::string out = o.train.out.empty() ? "runs/experiment" : o.train.out;
  // Resolve every config first, so a bad value fails before the first run.
  struct Run {
    RunOptions opt;
    std::string method, size, lambda;
    uint64_t seed;
  };
  std::vector<Run> runs;
  for (auto& size : sizes)
    for (auto& m : methods)
      for (auto& lam : lambdas)
        for (int s = 1; s <= o.seeds; ++s) {
          TrainFlags f = o.train;
          f.method = m;
          train::TrainConfig c = f.resolve();
          c.intrinsic.method = (m == "llm-argmax" || m == "llm-cot-argmax") ? "ige" : m;
          if (m == "llm-cot-argmax") c.llm.cot = true;
          c.seed = static_cast<uint64_t>(s);
          if (!lam.empty()) {
            double v = std::stod(lam);
            if (train::method_uses_llm(c.intrinsic.method))
              c.intrinsic.lambda_ige = v;
            else
              c.intrinsic.lambda_count = c.intrinsic.lambda_icm = c.intrinsic.lambda_rnd = v;
          }
          train::validate(c);
          Run r;
          r.method = m, r.size = size, r.lambda = lam, r.seed = c.seed;
          r.opt.scene = o.train.scene.scene();
          r.opt.args = o.train.scene.args();
          if (sized) r.opt.args["size"] = size;
          r.opt.config = c;
          r.opt.policy = (m == "llm-argmax" || m == "llm-cot-argmax") ? m : "";
          r.opt.out = (fs::path(out) / (!sized ? size : "size" + size) / m /
                       ("lambda" + (lam.empty() ? std::string("default") : lam)) /
                       ("seed" + std::to_string(s)))
                          .string();
          r.opt.progress = !o.train.quiet;
          r.opt.label = "[" + (!sized ? size : "size " + size) + " " + m +
                        (lam.empty() ? "" : " lambda " + lam) + " seed " + std::to_string(s) + "] ";
          runs.push_back(std::move(r));
        }
  fs::create_directories(out);
  std::ofstream curves(fs::path(out) / "curves.csv"), finals(fs::path(out) / "final.csv");
  curves << "size,method,lambda,seed,env_steps,eval_return,eval_success,eval_return_sample,"
            "eval_success_sample\n";
  finals << "size,method,lambda,seed,final_eval_return,final_eval_success,env_steps,"
            "final_eval_return_sample,final_eval_success_sample\n";
  int kept = 0;
  for (auto& r : runs) {
    nlohmann::json s;
    if (finished(r.opt.out, r.opt)) {
      std::ifstream sf(fs::path(r.opt.out) / "summary.json");
      s = nlohmann::json::parse(sf);
      ++kept;
      if (!o.train.quiet) std::fprintf(stderr, "%sfinished before, kept\n", r.opt.label.c_str());
    } else {
      s = run_training(r.opt);
    }
    const double lam = r.lambda.empty() ? (train::method_uses_llm(r.opt.config.intrinsic.method)
                                               ? r.opt.config.intrinsic.lambda_ige
                                               : r.opt.config.intrinsic.lambda_count)
                                        : std::stod(r.lambda);
    std::ifstream m(fs::path(r.opt.out) / "metrics.csv");
    std::string line;
    std::getline(m, line);
    while (std::getline(m, line)) {
      std::stringstream in(line);
      std::vector<std::string> col;
      std::string x;
      while (std::getline(in, x, ',')) col.push_back(x);
      if (col.size() < 5) continue;
      // Runs from before the sampled evaluation have no columns 12 and 13: empty fields.
      curves << r.size << "," << r.method << "," << lam << "," << r.seed << "," << col[0] << ","
             << col[3] << "," << col[4] << "," << (col.size() > 11 ? col[11] : "") << ","
             << (col.size() > 12 ? col[12] : "") << "\n";
    }
    finals << r.size << "," << r.method << "," << lam << "," << r.seed << ","
           << s["final_eval_return"].get<double>() << "," << s["final_eval_success"].get<double>()
           << "," << s["env_steps"].get<long long>();
    // Empty for runs from before the sampled evaluation or trained with --eval-sample false.
    for (const char* k : {"final_eval_return_sample", "final_eval_success_sample"}) {
      finals << ",";
      if (s.contains(k) && s[k].is_number()) finals << s[k].get<double>();
    }
    finals << "\n";
    curves.flush(), finals.flush();
  }
  curves.close(), finals.close();
  run_plot(o.python, script, out);
  std::fprintf(stderr, "experiment: %zu runs (%d kept from before); figures and CSVs in %s\n",
               runs.size(), kept, out.c_str());
  std::printf("%s\n", nlohmann::json{{"runs", runs.size()},
                                     {"kept", kept},
                                     {"out", out},
                                     {"curves_csv", (fs::path(out) / "curves.csv").string()},
                                     {"final_csv", (fs::path(out) / "final.csv").string()},
                                     {"returns_png", (fs::path(out) / "returns.png").string()}}
                          .dump()
                          .c_str());
}

CommandRegistrar reg("experiment", [](CLI::App& app) {
  auto o = std::make_shared<ExperimentOptions>();
  auto* cmd = app.add_subcommand(
      "experiment",
      "A grid of `ige train` runs and the paper's figures: DIR/returns.png (normalised eval "
      "return vs env steps, mean and std over seeds, one panel per DeepSea size or the ROMAN "
      "case) from DIR/curves.csv, DIR/lambda_sensitivity.png from DIR/final.csv when several "
      "--lambdas are given. Runs already finished with the same config are kept (resume)");
  o->train.add_to(cmd);
  cmd->add_option("--methods", o->methods, "comma-separated methods")->capture_default_str();
  cmd->add_option("--sizes", o->sizes, "comma-separated DeepSea sizes")->capture_default_str();
  cmd->add_option("--seeds", o->seeds, "seeds per cell (1..N)")->capture_default_str();
  cmd->add_option("--lambdas", o->lambdas, "comma-separated lambdas (default: --lambda)");
  cmd->add_option("--plot-script", o->plot_script, "the plotting script (default: found)");
  cmd->add_option("--python", o->python, "the Python with matplotlib")->capture_default_str();
  cmd->callback([o] { run(*o); });
});

}  // namespace
}  // namespace ige::app
