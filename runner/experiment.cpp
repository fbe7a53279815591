#include "runner/experiment.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/comm.hpp"
#include "engine/error.hpp"
#include "runner/metrics.hpp"
#include "runner/plot.hpp"
#include "runner/progress.hpp"
#include "runner/record.hpp"
#include "runner/stats.hpp"
#include "runner/training.hpp"
#include "scenes/registry.hpp"

namespace ige::run {
namespace {
namespace fs = std::filesystem;

// Solved: the first evaluation from which eval_success stays >= 0.9 to the run's end.
constexpr double kSolved = 0.9;

// One row of DIR/summary.csv: a (size, method, lambda) cell over its seeds.
struct Cell {
  std::string size, method;
  double lambda = 0;
  std::vector<double> final_return, final_success, final_return_sample, final_progress;
  std::vector<long long> solved_at;  // env steps, one per solved seed
  int seeds = 0;
  std::string rater, error_model, error_rate;  // run::rater_of
};

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}
double stdev(const std::vector<double>& v) {  // population std (ddof 0), as the figures' bands
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return v.empty() ? 0 : std::sqrt(s / static_cast<double>(v.size()));
}
std::string num(double x) {
  if (std::isnan(x)) return "";
  char b[32];
  std::snprintf(b, sizeof b, "%.3f", x);
  return b;
}
std::string pval(double p) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", p);
  return b;
}

// The cell's final success: its mean's bootstrap interval over seeds (runner/stats.hpp).
stats::Interval success_ci(const Cell& c) {
  return stats::bootstrap_mean_ci(c.final_success);
}

// Each cell against the `rl` cell of its size (and lambda, when the grid has one of that
// lambda): Fisher's exact test on solved seeds. Empty when the grid has no rl.
nlohmann::json comparisons(const std::vector<Cell>& cells) {
  nlohmann::json out = nlohmann::json::array();
  for (const Cell& c : cells) {
    if (c.method == "rl") continue;
    const Cell* base = nullptr;
    for (const Cell& b : cells)
      if (b.method == "rl" && b.size == c.size && (!base || b.lambda == c.lambda)) base = &b;
    if (!base) continue;
    const int a = static_cast<int>(c.solved_at.size()), b = c.seeds - a;
    const int x = static_cast<int>(base->solved_at.size()), y = base->seeds - x;
    char lam[32], blam[32];
    std::snprintf(lam, sizeof lam, "%g", c.lambda);
    std::snprintf(blam, sizeof blam, "%g", base->lambda);
    out.push_back({{"size", c.size},
                   {"method", c.method},
                   {"lambda", lam},
                   {"rater", c.rater},
                   {"error_model", c.error_model},
                   {"error_rate", c.error_rate},
                   {"solved_seeds", a},
                   {"seeds", c.seeds},
                   {"baseline", "rl"},
                   {"baseline_lambda", blam},
                   {"baseline_solved_seeds", x},
                   {"baseline_seeds", base->seeds},
                   {"test", "fisher_exact"},
                   {"p_two_sided", stats::fisher_exact_two_sided(a, b, x, y)},
                   {"p_greater", stats::fisher_exact_greater(a, b, x, y)}});
  }
  return out;
}

// DIR/summary.csv and DIR/summary.md: per cell, solved seeds / seeds, mean and std of the final
// greedy return and success (and the sampled return where evaluated), median steps to solve, the
// rater, the final success's 95 % bootstrap interval and IQM over seeds, the final progress;
// DIR/summary.json: the cells and the comparisons against rl (Fisher's exact test).
void write_summary(const std::string& out, const std::vector<Cell>& cells) {
  std::ofstream csv(fs::path(out) / "summary.csv"), md(fs::path(out) / "summary.md");
  csv << "size,method,lambda,seeds,solved_seeds,final_return_mean,final_return_std,"
         "final_success_mean,final_success_std,final_return_sample_mean,"
         "median_steps_to_solve,rater,error_model,error_rate,ci_low,ci_high,final_success_iqm,"
         "final_progress_mean\n";
  md << "| size | method | lambda | rater | solved seeds | final return (mean +- std) | final "
        "success (mean +- std) | 95 % CI of the success (bootstrap over seeds) | sampled return | "
        "final progress | median steps to solve "
        "|\n|---|---|---|---|---|---|---|---|---|---|---|\n";
  nlohmann::json jcells = nlohmann::json::array();
  for (const Cell& c : cells) {
    std::string median;
    if (!c.solved_at.empty()) {
      std::vector<long long> s = c.solved_at;
      std::sort(s.begin(), s.end());
      const size_t n = s.size();
      median = std::to_string(n % 2 ? s[n / 2] : (s[n / 2 - 1] + s[n / 2]) / 2);
    }
    char lam[32];
    std::snprintf(lam, sizeof lam, "%g", c.lambda);
    const std::string sampled = c.final_return_sample.size() == static_cast<size_t>(c.seeds)
                                    ? num(mean(c.final_return_sample))
                                    : std::string();
    const stats::Interval ci = success_ci(c);
    // Progress only where every seed measured it (runs from before it, or a scene without it).
    const double progress = c.final_progress.size() == static_cast<size_t>(c.seeds)
                                ? stats::mean(c.final_progress)
                                : std::nan("");
    csv << c.size << "," << c.method << "," << lam << "," << c.seeds << "," << c.solved_at.size()
        << "," << num(mean(c.final_return)) << "," << num(stdev(c.final_return)) << ","
        << num(mean(c.final_success)) << "," << num(stdev(c.final_success)) << "," << sampled << ","
        << median << "," << c.rater << "," << c.error_model << "," << c.error_rate << ","
        << num(ci.low) << "," << num(ci.high) << "," << num(stats::iqm(c.final_success)) << ","
        << num(progress) << "\n";
    std::string rater = c.rater;
    if (!c.error_model.empty())
      rater += c.error_model == "none" ? " (exact oracle, error rate 0)"
                                       : " (" + c.error_model + ", p = " + c.error_rate + ")";
    md << "| " << c.size << " | " << c.method << " | " << lam << " | " << rater << " | "
       << c.solved_at.size() << " / " << c.seeds << " | " << num(mean(c.final_return)) << " +- "
       << num(stdev(c.final_return)) << " | " << num(mean(c.final_success)) << " +- "
       << num(stdev(c.final_success)) << " | [" << num(ci.low) << ", " << num(ci.high) << "] | "
       << (sampled.empty() ? "-" : sampled) << " | "
       << (std::isnan(progress) ? std::string("-") : num(progress)) << " | "
       << (median.empty() ? "never" : median) << " |\n";
    jcells.push_back({{"size", c.size},
                      {"method", c.method},
                      {"lambda", lam},
                      {"rater", c.rater},
                      {"error_model", c.error_model},
                      {"error_rate", c.error_rate},
                      {"seeds", c.seeds},
                      {"solved_seeds", c.solved_at.size()},
                      {"final_success_mean", mean(c.final_success)},
                      {"ci_low", ci.low},
                      {"ci_high", ci.high},
                      {"final_success_iqm", stats::iqm(c.final_success)},
                      {"final_progress_mean",
                       std::isnan(progress) ? nlohmann::json() : nlohmann::json(progress)}});
  }
  const nlohmann::json cmp = comparisons(cells);
  if (!cmp.empty()) {
    md << "\nSolved seeds against rl, Fisher's exact test (two-sided p; one-sided: the method "
          "solves more often):\n\n| size | method | lambda | solved | rl solved | p (two-sided) | "
          "p (one-sided) |\n|---|---|---|---|---|---|---|\n";
    for (const auto& k : cmp)
      md << "| " << k["size"].get<std::string>() << " | " << k["method"].get<std::string>() << " | "
         << k["lambda"].get<std::string>() << " | " << k["solved_seeds"].get<int>() << " / "
         << k["seeds"].get<int>() << " | " << k["baseline_solved_seeds"].get<int>() << " / "
         << k["baseline_seeds"].get<int>() << " | " << pval(k["p_two_sided"].get<double>()) << " | "
         << pval(k["p_greater"].get<double>()) << " |\n";
  }
  nlohmann::json j{{"cells", jcells},
                   {"comparisons", cmp},
                   {"statistics",
                    {{"ci", "95 % percentile bootstrap of the mean final success over seeds"},
                     {"bootstrap_resamples", 10000},
                     {"bootstrap_seed", stats::kBootstrapSeed},
                     {"iqm", "mean of the middle 50 % of seeds (scipy trim_mean 0.25)"},
                     {"solved", "eval success >= 0.9 from an evaluation to the run's end"}}}};
  std::ofstream(fs::path(out) / "summary.json") << j.dump(2) << "\n";
}

std::vector<std::string> split(const std::string& s, const std::string& flag) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string x;
  while (std::getline(in, x, ','))
    if (!x.empty()) out.push_back(x);
  if (out.empty()) throw UsageError(flag + ": give a comma-separated list");
  return out;
}

// Whether `revision` (a run's, "" when it predates revisions) is `since` or later; no `since`:
// never.
bool revision_at_least(const std::string& revision, const std::string& since) {
  auto number = [](const std::string& v) {
    if (v.empty() || v.size() > 9 || v.find_first_not_of("0123456789") != std::string::npos)
      return -1L;
    return std::stol(v);
  };
  const long n = number(revision), s = number(since);
  return s >= 0 && n >= s;
}

bool same_config(const nlohmann::json& c, const RunSpec& r);

// The run in `dir` was started with exactly this config (scene, its flags, policy, training).
bool same_run(const fs::path& dir, const RunSpec& r) {
  std::ifstream cf(dir / "config.json");
  if (!cf) return false;
  nlohmann::json c = nlohmann::json::parse(cf, nullptr, false);
  if (c.is_discarded() || !c.is_object()) return false;
  try {
    return same_config(c, r);
  } catch (const nlohmann::json::exception&) {
    return false;  // a field of the wrong type: a damaged config, train it again
  }
}

bool same_config(const nlohmann::json& c, const RunSpec& r) {
  // The thread count is not part of what a run computes (same seed, same numbers with any
  // count): a run finished with another --threads is kept.
  nlohmann::json had, want = train::to_json(r.config);
  try {
    had = train::upgrade_run_config(c.value("train", nlohmann::json::object()));
  } catch (const UsageError&) {
    return false;  // a config this build cannot read: train it again
  }
  had = train::without_unread_keys(had);
  want = train::without_unread_keys(want);
  // Nor is how often it wrote its resume file.
  for (const char* k : {"threads", "checkpoint_every"}) had.erase(k), want.erase(k);
  // A run of an earlier revision of the scene's model computed other numbers: train it again,
  // unless the scene says that revision differs only in defaults and the run's flags with its
  // defaults written out are the ones asked for.
  if (c.value("scene", "") != r.scene) return false;
  const SceneInfo& info = scene_info(r.scene);
  const std::string revision = c.value("scene_revision", "");
  SceneArgs args;
  try {
    args = c.value("scene_args", nlohmann::json::object()).get<SceneArgs>();
  } catch (const nlohmann::json::exception&) {
    return false;
  }
  if (revision != info.revision) {
    // Not a later revision's run (a newer build's), nor one before exact_since.
    if (!revision_at_least(revision, info.exact_since) ||
        !revision_at_least(info.revision, revision))
      return false;
    if (info.args_of_revision) args = info.args_of_revision(revision, std::move(args));
  }
  return args == r.args && c.value("policy", "") == policy_name(r.policy) && had == want;
}

}  // namespace

nlohmann::json run_experiment(const ExperimentSpec& o) {
  auto methods = split(o.methods, "--methods");
  // A scene with a --size flag (DeepSea) has one panel per grid size; one without (ROMAN) has one
  // panel, named by its --case when it has one.
  const SceneInfo& info = scene_info(o.base.scene);
  const bool sized = info.has_flag("size");
  if (!sized && o.sizes_given)
    throw UsageError("--sizes: --scene " + info.name + " has no grid sizes" +
                     (info.has_flag("case") ? "; it trains one --case" : ""));
  auto panel = [&] {
    if (!info.has_flag("case")) return info.name;
    const SceneArgs a = o.base.scene_args;
    if (a.count("case")) return "case" + a.at("case");
    for (const auto& f : info.flags)
      if (f.name == "case") return "case" + f.default_value;
    return info.name;
  };
  // The scene's own --size names a one-size grid; with --sizes as well it would be overridden.
  const SceneArgs given_args = o.base.scene_args;
  if (sized && given_args.count("size") && o.sizes_given)
    throw UsageError("--size and --sizes: give one of them (--sizes 64,128 for a grid of sizes)");
  const std::string size_list = sized && given_args.count("size") ? given_args.at("size") : o.sizes;
  auto sizes = sized ? split(size_list, "--sizes") : std::vector<std::string>{panel()};
  std::vector<std::string> lambdas =
      o.lambdas.empty() ? std::vector<std::string>{""} : split(o.lambdas, "--lambdas");
  // Seeds per size: the paper's counts, one count for all, or one per --sizes entry.
  std::vector<int> seeds_of;
  {
    const std::vector<std::string> given = split(o.seeds, "--seeds");
    if (given.size() != 1 && given.size() != sizes.size())
      throw UsageError("--seeds: give paper, one count, or one count per --sizes entry (" +
                       std::to_string(sizes.size()) + ")");
    for (size_t i = 0; i < sizes.size(); ++i) {
      const std::string& g = given[given.size() == 1 ? 0 : i];
      int n = 0;
      if (g == "paper") {
        SceneArgs a = o.base.scene_args;
        if (sized) a["size"] = sizes[i];
        n = info.paper_seeds ? info.paper_seeds(a) : 1;
      } else {
        char* end = nullptr;
        const long v = std::strtol(g.c_str(), &end, 10);
        if (*end || v < 1 || v > 1000)
          throw UsageError("--seeds: '" + g + "' is not paper or a count from 1 to 1000");
        n = static_cast<int>(v);
      }
      seeds_of.push_back(n);
    }
  }
  // Env steps per size: a larger grid needs a longer run (w_i decays over the run's budget).
  std::vector<int64_t> steps_of;
  if (!o.size_steps.empty()) {
    if (!sized) throw UsageError("--size-steps: --scene " + info.name + " has no grid sizes");
    if (o.env_steps_given) throw UsageError("--size-steps and --env-steps: give one of them");
    for (const std::string& g : split(o.size_steps, "--size-steps")) {
      char* end = nullptr;
      const long long v = std::strtoll(g.c_str(), &end, 10);
      if (g.empty() || *end || v < 1)
        throw UsageError("--size-steps: '" + g + "' is not a positive number of env steps");
      steps_of.push_back(v);
    }
    if (steps_of.size() != sizes.size())
      throw UsageError("--size-steps: give one count per --sizes entry (" +
                       std::to_string(sizes.size()) + ")");
  }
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
  check_python(o.python);
  const std::string& out = o.out;
  // Resolve every config first, so a bad value fails before the first run.
  struct Run {
    RunSpec opt;
    std::string method, size, lambda;
    uint64_t seed;
  };
  std::vector<Run> runs;
  for (size_t si = 0; si < sizes.size(); ++si)
    for (auto& m : methods)
      for (auto& lam : lambdas)
        for (int s = 1; s <= seeds_of[si]; ++s) {
          const std::string& size = sizes[si];
          RunRequest req = o.base;
          req.method = m;  // over a --config file's method, with m's own defaults
          train::TrainConfig c = resolve_config(req);
          c.seed = static_cast<uint64_t>(s);
          if (!steps_of.empty()) c.env_steps = steps_of[si];
          if (!lam.empty()) set_lambda(c, m, std::stod(lam));
          train::validate(c);
          Run r;
          r.method = m, r.size = size, r.lambda = lam, r.seed = c.seed;
          r.opt.scene = o.base.scene;
          r.opt.args = o.base.scene_args;
          if (sized) r.opt.args["size"] = size;
          r.opt.config = c;
          r.opt.policy = policy_of_method(m);
          r.opt.out = (fs::path(out) / (!sized ? size : "size" + size) / m /
                       ("lambda" + (lam.empty() ? std::string("default") : lam)) /
                       ("seed" + std::to_string(s)))
                          .string();
          r.opt.label = "[" + (!sized ? size : "size " + size) + " " + m +
                        (lam.empty() ? "" : " lambda " + lam) + " seed " + std::to_string(s) + "] ";
          runs.push_back(std::move(r));
        }
  for (size_t k = 0; k < runs.size(); ++k)  // "[run 3/12 size 8 rl seed 1] "
    runs[k].opt.label = "[run " + std::to_string(k + 1) + "/" + std::to_string(runs.size()) + " " +
                        runs[k].opt.label.substr(1);
  // Under mpirun the runs are dealt out over the ranks (run i to rank i mod R), each trained by
  // its rank alone; once every rank is done, rank 0 reads every run's files and writes the
  // experiment's, the same as one process writes.
  Comm& comm = Comm::world();
  int kept = 0;
  for (size_t i = 0; i < runs.size(); ++i) {
    if (static_cast<int>(i % static_cast<size_t>(comm.size())) != comm.rank()) continue;
    Run& r = runs[i];
    if (comm.size() > 1) r.opt.label = "rank " + std::to_string(comm.rank()) + " " + r.opt.label;
    const bool same = same_run(r.opt.out, r.opt);
    if (same && run_completed(r.opt.out)) {
      ++kept;
      if (!o.quiet) std::fprintf(stderr, "%sfinished before, kept\n", r.opt.label.c_str());
      continue;
    }
    // A run of this config that was killed goes on from its last resume file.
    r.opt.resume = same && fs::exists(fs::path(r.opt.out) / "checkpoint" / "resume.bin");
    bool stopped = false;
    auto train_it = [&] {
      TerminalProgress progress(!o.quiet, r.opt.label);  // each rank trains its runs alone
      RunCallbacks cb = progress.callbacks();
      cb.stop_requested = o.stop_requested;
      stopped = run_training(r.opt, cb).value("interrupted", false);
      progress.close();
    };
    try {
      train_it();
    } catch (const UsageError& e) {
      if (!r.opt.resume) throw;
      std::fprintf(stderr, "%scannot resume (%s): trained again\n", r.opt.label.c_str(), e.what());
      r.opt.resume = false;
      train_it();
    }
    if (stopped)
      return {{"interrupted", true}, {"runs", runs.size()}, {"done", i},
              {"kept", kept},        {"out", out},          {"stopped_run", r.opt.out}};
  }
  {
    int all = 0;
    for (const std::string& k : comm.allgather_strings({std::to_string(kept)})) all += std::stoi(k);
    kept = all;
  }
  if (!comm.root()) return nullptr;
  fs::create_directories(out);
  std::ofstream curves(fs::path(out) / "curves.csv"), finals(fs::path(out) / "final.csv");
  curves << "size,method,lambda,seed,env_steps,eval_return,eval_success,eval_return_sample,"
            "eval_success_sample,eval_progress,eval_progress_sample\n";
  finals << "size,method,lambda,seed,final_eval_return,final_eval_success,env_steps,"
            "final_eval_return_sample,final_eval_success_sample,final_eval_progress\n";
  std::vector<Cell> cells;
  for (auto& r : runs) {
    nlohmann::json s;
    {
      std::ifstream sf(fs::path(r.opt.out) / "summary.json");
      s = nlohmann::json::parse(sf, nullptr, false);
      if (s.is_discarded() || !s.is_object() || !s.contains("completed") || s["completed"] != true)
        throw RuntimeFailure("experiment: " + (fs::path(r.opt.out) / "summary.json").string() +
                             " is missing or not a finished run's");
    }
    const double lam = r.lambda.empty() ? lambda_of(r.opt.config) : std::stod(r.lambda);
    // metrics.csv by column name (runner/metrics.hpp); runs from before the sampled evaluation
    // lack its columns: empty fields.
    const CsvTable m = CsvTable::read((fs::path(r.opt.out) / "metrics.csv").string());
    long long solved_at = -1;  // env steps of the first evaluation of the final run >= kSolved
    for (size_t row = 0; row < m.rows(); ++row) {
      if (m.number(row, "eval_success").value_or(0) >= kSolved) {
        if (solved_at < 0) solved_at = std::strtoll(m.text(row, "env_steps").c_str(), nullptr, 10);
      } else {
        solved_at = -1;
      }
      curves << r.size << "," << r.method << "," << lam << "," << r.seed << ","
             << m.text(row, "env_steps") << "," << m.text(row, "eval_return") << ","
             << m.text(row, "eval_success") << "," << m.text(row, "eval_return_sample") << ","
             << m.text(row, "eval_success_sample") << "," << m.text(row, "eval_progress") << ","
             << m.text(row, "eval_progress_sample") << "\n";
    }
    finals << r.size << "," << r.method << "," << lam << "," << r.seed << ","
           << s["final_eval_return"].get<double>() << "," << s["final_eval_success"].get<double>()
           << "," << s["env_steps"].get<long long>();
    // Empty for runs from before the sampled evaluation or trained with --eval-sample false.
    for (const char* k :
         {"final_eval_return_sample", "final_eval_success_sample", "final_eval_progress"}) {
      finals << ",";
      if (s.contains(k) && s[k].is_number()) finals << s[k].get<double>();
    }
    finals << "\n";
    curves.flush(), finals.flush();
    if (cells.empty() || cells.back().size != r.size || cells.back().method != r.method ||
        cells.back().lambda != lam)
      cells.push_back(Cell{r.size, r.method, lam, {}, {}, {}, {}, {}, 0, "", "", ""});
    Cell& c = cells.back();
    const Rater who = rater_of(r.opt.config, r.method);
    c.rater = who.name, c.error_model = who.error_model, c.error_rate = who.error_rate;
    ++c.seeds;
    c.final_return.push_back(s["final_eval_return"].get<double>());
    c.final_success.push_back(s["final_eval_success"].get<double>());
    if (s.contains("final_eval_return_sample") && s["final_eval_return_sample"].is_number())
      c.final_return_sample.push_back(s["final_eval_return_sample"].get<double>());
    if (s.contains("final_eval_progress") && s["final_eval_progress"].is_number())
      c.final_progress.push_back(s["final_eval_progress"].get<double>());
    if (solved_at >= 0) c.solved_at.push_back(solved_at);
  }
  curves.close(), finals.close();
  write_summary(out, cells);
  run_plot(o.python, script, out);
  return {{"runs", runs.size()},
          {"kept", kept},
          {"out", out},
          {"curves_csv", (fs::path(out) / "curves.csv").string()},
          {"final_csv", (fs::path(out) / "final.csv").string()},
          {"summary_csv", (fs::path(out) / "summary.csv").string()},
          {"summary_json", (fs::path(out) / "summary.json").string()},
          {"returns_png", (fs::path(out) / "returns.png").string()}};
}

}  // namespace ige::run
