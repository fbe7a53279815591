#include "runner/robustness.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "engine/comm.hpp"
#include "engine/durable_file.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "runner/evaluation.hpp"
#include "runner/plot.hpp"
#include "runner/stats.hpp"
#include "scenes/registry.hpp"

namespace ige::run {
namespace {
namespace fs = std::filesystem;

constexpr const char* kCsv = "robustness.csv";
constexpr const char* kJournal = "robustness.cells.jsonl";
constexpr const char* kHeader =
    "run,method,seed,case,noise,episodes,successes,success_rate,ci_low,ci_high,mean_decisions,"
    "progress,rater\n";

// The shortest text that reads back as the same double (0.5 -> "0.5").
std::string shortest(double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string x;
  while (std::getline(in, x, ','))
    if (!x.empty()) out.push_back(x);
  return out;
}

std::vector<int> parse_cases(const std::string& s) {
  std::vector<int> out;
  auto num = [&](const std::string& t) {
    int v = 0;
    auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (t.empty() || r.ec != std::errc() || r.ptr != t.data() + t.size() || v < 1 || v > 7)
      throw UsageError("--cases: '" + t + "' is not a case 1 to 7 (give e.g. 1-7 or 2,4,7)");
    return v;
  };
  for (const auto& tok : split(s)) {
    size_t dash = tok.find('-');
    int a = num(tok.substr(0, dash)), b = dash == std::string::npos ? a : num(tok.substr(dash + 1));
    if (b < a) throw UsageError("--cases: '" + tok + "' runs backwards");
    for (int c = a; c <= b; ++c) {
      if (std::find(out.begin(), out.end(), c) != out.end())
        throw UsageError("--cases: case " + std::to_string(c) + " is given twice");
      out.push_back(c);
    }
  }
  if (out.empty()) throw UsageError("--cases: give cases 1 to 7, e.g. 1-7 or 2,4,7");
  return out;
}

std::vector<std::string> parse_noise(const std::string& s) {
  std::vector<std::string> out;
  for (const auto& tok : split(s)) {
    double v = 0;
    auto r = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (r.ec != std::errc() || r.ptr != tok.data() + tok.size() || !(v >= 0 && v <= 2))
      throw UsageError("--noise-cm: '" + tok + "' is not a noise level 0 to 2 (cm)");
    std::string n = shortest(v);
    if (std::find(out.begin(), out.end(), n) != out.end())
      throw UsageError("--noise-cm: " + n + " is given twice");
    out.push_back(n);
  }
  if (out.empty()) throw UsageError("--noise-cm: give noise levels in cm, e.g. 0,0.5,1,1.5,2");
  return out;
}

// A model of the grid: a trained run, or the oracle / random policy by name.
struct Model {
  std::string name;  // as given in --runs: the CSV's run column
  std::string method, seed;
  std::string rater = "none";  // who rated the run's states in training (run::rater_label)
  SceneArgs args;              // scene flags without case and noise-cm
  std::string id;              // the journal's model key
  TrainedRun run;              // policy set for trained runs
};

struct Cell {
  size_t model;
  int case_id;
  std::string noise;
  std::string key;  // canonical JSON of what decides the result
  bool done = false;
  int episodes = 0, successes = 0;
  double decision_sum = 0;
  /// Sum of the episodes' partial progress; NaN for a cell journaled before it was measured.
  double progress_sum = std::numeric_limits<double>::quiet_NaN();
};

// A journal line's progress_sum (absent in lines written before it was measured: NaN).
double progress_of(const nlohmann::json& j) {
  return j.contains("progress_sum") && j["progress_sum"].is_number()
             ? j["progress_sum"].get<double>()
             : std::numeric_limits<double>::quiet_NaN();
}

// The journal: one JSON line per finished cell, appended with write + fsync.
class Journal {
 public:
  explicit Journal(const fs::path& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_APPEND, 0644);
    if (fd_ < 0) throw UsageError("--out: cannot write " + path.string());
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0)
      throw UsageError("--out: another `ige robustness` is writing " + path.string());
    std::string text;
    read_whole_file(path, text);
    // A line cut short by a kill has no newline: drop it, so the next line starts clean.
    size_t keep = text.rfind('\n');
    keep = keep == std::string::npos ? 0 : keep + 1;
    if (keep < text.size() && ::ftruncate(fd_, static_cast<off_t>(keep)) != 0)
      throw RuntimeFailure("cannot truncate " + path.string());
    std::stringstream lines(text.substr(0, keep));
    std::string line;
    while (std::getline(lines, line)) {
      nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded() || !j.contains("key") || !j.contains("successes")) continue;
      cells_[j["key"].dump()] = j;
    }
  }
  ~Journal() {
    if (fd_ >= 0) ::close(fd_);
  }
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  const nlohmann::json* find(const std::string& key) const {
    auto it = cells_.find(key);
    return it == cells_.end() ? nullptr : &it->second;
  }
  void append(const nlohmann::json& j) {
    std::string line = j.dump() + "\n";
    size_t off = 0;
    while (off < line.size()) {
      ssize_t w = ::write(fd_, line.data() + off, line.size() - off);
      if (w <= 0) throw RuntimeFailure("cannot append to " + path_.string());
      off += static_cast<size_t>(w);
    }
    if (::fsync(fd_) != 0) throw RuntimeFailure("cannot sync " + path_.string());
    cells_[j["key"].dump()] = j;
  }

 private:
  fs::path path_;
  int fd_ = -1;
  std::map<std::string, nlohmann::json> cells_;
};

std::string csv_text(const std::vector<Model>& models, const std::vector<Cell>& cells) {
  std::string s = kHeader;
  for (const Cell& c : cells) {
    if (!c.done) continue;
    const Model& m = models[c.model];
    char buf[160], progress[32] = "";  // the mean progress, empty when not measured
    if (!std::isnan(c.progress_sum))
      std::snprintf(progress, sizeof progress, "%.4f", c.progress_sum / c.episodes);
    const stats::Interval ci = stats::wilson_interval(c.successes, c.episodes);  // 95 %
    std::snprintf(buf, sizeof buf, ",%d,%s,%d,%d,%.4f,%.4f,%.4f,%.3f,%s,", c.case_id,
                  c.noise.c_str(), c.episodes, c.successes,
                  static_cast<double>(c.successes) / c.episodes, ci.low, ci.high,
                  c.decision_sum / c.episodes, progress);
    s += m.name + "," + m.method + "," + m.seed + buf + m.rater + "\n";
  }
  return s;
}

}  // namespace

nlohmann::json run_robustness(const RobustnessSpec& o) {
  if (o.runs.empty())
    throw UsageError("--runs: give one or more `ige train --scene " +
                     std::string(kRobustnessScene) + "` run folders (or oracle)");
  if (o.episodes < 1) throw UsageError("--episodes must be at least 1");
  if (o.threads < 1 || o.threads > 256) throw UsageError("--threads: must be 1 to 256");
  const int envs = eval_env_count(o.envs, o.episodes);
  const std::vector<int> cases = parse_cases(o.cases);
  const std::vector<std::string> noises = parse_noise(o.noise);
  const SceneArgs& given = o.scene_args;
  const SceneInfo& scene = scene_info(kRobustnessScene);

  // Every model and its setup, checked before anything is written.
  std::vector<Model> models;
  std::set<std::string> names;
  for (const std::string& r : o.runs) {
    if (r.find_first_of(",\"\n\r") != std::string::npos)
      throw UsageError("--runs: '" + r + "': a run's name cannot hold a comma, quote or newline");
    if (!names.insert(r).second) throw UsageError("--runs: '" + r + "' is given twice");
    Model m;
    m.name = r;
    if (r == "oracle" || r == "random") {
      m.method = m.id = r;
      m.args = given;
    } else {
      m.run = load_run(r, "--runs");
      if (m.run.scene != scene.name)
        throw UsageError("--runs: '" + r + "' was trained on --scene " + m.run.scene +
                         "; ige robustness evaluates --scene " + scene.name + " runs");
      m.method = m.run.method;
      m.seed = m.run.seed;
      m.rater = m.run.rater;
      m.id = m.run.model_id;
      m.args = run_scene_args(m.run, scene.name, given);
    }
    m.args.erase("case");
    m.args.erase("noise-cm");
    SceneArgs probe = m.args;
    probe["case"] = std::to_string(cases.front());
    probe["noise-cm"] = noises.front();
    Executor one(1);
    auto env = make_env(scene.name, probe, 1, one);  // a bad scene flag fails here, naming it
    const int actions = env->action_space().n;
    if (m.run.policy && (static_cast<size_t>(m.run.policy->obs_dim()) != env->obs_dim() ||
                         m.run.policy->num_actions() != actions))
      throw UsageError("--runs: '" + r + "' takes " + std::to_string(m.run.policy->obs_dim()) +
                       " observation values and " + std::to_string(m.run.policy->num_actions()) +
                       " actions; --scene " + scene.name + " gives " +
                       std::to_string(env->obs_dim()) + " and " + std::to_string(actions));
    models.push_back(std::move(m));
  }

  // The grid in its fixed order: model, then noise, then case.
  std::vector<Cell> cells;
  for (size_t mi = 0; mi < models.size(); ++mi)
    for (const std::string& noise : noises)
      for (int c : cases) {
        const Model& m = models[mi];
        const bool trained = !m.run.dir.empty();
        nlohmann::json key{{"model", m.id},
                           {"case", c},
                           {"noise", noise},
                           {"episodes", o.episodes},
                           {"seed", o.seed},
                           {"envs", envs},
                           {"greedy", trained && o.greedy},
                           {"scene_args", m.args},
                           // What changes the numbers beside the flags: the scene's model and
                           // the evaluation loop.
                           {"scene_revision", scene.revision},
                           {"eval_loop", kEvalLoopRevision}};
        cells.push_back(Cell{mi, c, noise, key.dump()});
      }

  // Under mpirun the pending cells are dealt out over the ranks in grid order (cell k of the
  // pending list to rank k mod R), one round of R cells at a time; rank 0 alone keeps the journal
  // and the CSV, appending each round's cells in grid order, so the files are one process's.
  Comm& comm = Comm::world();
  const bool writer = comm.root();
  const fs::path dir(o.out);
  std::error_code ec;
  if (writer) fs::create_directories(dir, ec);
  if (ec) throw UsageError("--out: cannot create '" + dir.string() + "': " + ec.message());
  const std::string script = writer ? find_script("plot_robustness.py", o.plot_script) : "";
  if (writer) check_python(o.python);
  std::unique_ptr<Journal> journal;
  if (writer) journal = std::make_unique<Journal>(dir / kJournal);
  int reused = 0;
  std::string done_cells;  // rank 0's reused cells, for the other ranks
  if (writer) {
    nlohmann::json d = nlohmann::json::array();
    for (size_t i = 0; i < cells.size(); ++i)
      if (const nlohmann::json* j = journal->find(cells[i].key))
        d.push_back({i, j->at("episodes"), j->at("successes"), j->at("decision_sum"),
                     std::isnan(progress_of(*j)) ? nlohmann::json() : j->at("progress_sum")});
    done_cells = d.dump();
  }
  comm.bcast(done_cells);
  for (const auto& e : nlohmann::json::parse(done_cells)) {
    Cell& c = cells.at(e[0].get<size_t>());
    c.done = true;
    c.episodes = e[1].get<int>();
    c.successes = e[2].get<int>();
    c.decision_sum = e[3].get<double>();
    c.progress_sum =
        e[4].is_number() ? e[4].get<double>() : std::numeric_limits<double>::quiet_NaN();
    ++reused;
  }
  const bool tty = ::isatty(2) != 0;
  const bool progress = !o.quiet && writer;
  if (progress && reused > 0)
    std::fprintf(stderr, "robustness: %d of %zu cells already in %s; computing the other %zu\n",
                 reused, cells.size(), (dir / kJournal).c_str(), cells.size() - reused);
  if (writer) write_file_durably(dir / kCsv, csv_text(models, cells));

  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  Executor exec(o.threads);
  int computed = 0;
  std::vector<size_t> open_cells;  // not in the journal, in grid order
  for (size_t i = 0; i < cells.size(); ++i)
    if (!cells[i].done) open_cells.push_back(i);
  const int pending = static_cast<int>(open_cells.size());
  const size_t ranks = static_cast<size_t>(comm.size());
  for (size_t round = 0; round * ranks < open_cells.size(); ++round) {
    if (ranks == 1 && o.stop_requested && o.stop_requested()) {
      if (progress && tty) std::fputc('\n', stderr);
      return {{"interrupted", true}, {"cells", cells.size()},      {"computed", computed},
              {"reused", reused},    {"left", pending - computed}, {"csv", (dir / kCsv).string()}};
    }
    const size_t k = round * ranks + static_cast<size_t>(comm.rank());
    std::string line;  // this rank's cell of the round as its journal line, or none
    const auto t0 = Clock::now();
    char label[256] = "";
    if (k < open_cells.size()) {
      Cell& c = cells[open_cells[k]];
      const Model& m = models[c.model];
      SceneArgs args = m.args;
      args["case"] = std::to_string(c.case_id);
      args["noise-cm"] = c.noise;
      auto env = make_env(scene.name, args, envs, exec);
      EvalSpec spec;
      spec.policy = m.run.dir.empty() ? m.method : "checkpoint";
      spec.checkpoint = m.run.policy.get();
      spec.greedy = o.greedy;
      spec.episodes = o.episodes;
      spec.seed = o.seed;
      std::snprintf(label, sizeof label, "robustness [%d/%d] %s case %d noise %s cm",
                    static_cast<int>(k) + 1, pending, m.name.c_str(), c.case_id, c.noise.c_str());
      double last_draw = -1;
      if (progress && tty)
        spec.progress = [&](int done, int total) {
          double t = std::chrono::duration<double>(Clock::now() - t0).count();
          if (t - last_draw < 0.2 && done < total) return;
          last_draw = t;
          std::fprintf(stderr, "\r%s: %d/%d episodes, %.0f s   ", label, done, total, t);
        };
      EvalStats s = run_episodes(*env, spec);
      line = nlohmann::json{{"key", nlohmann::json::parse(c.key)},
                            {"run", m.name},
                            {"episodes", s.episodes},
                            {"successes", s.successes},
                            {"decision_sum", s.decision_sum},
                            {"return_sum", s.return_sum},
                            {"progress_sum", s.progress_sum},
                            {"failed_at", s.failed_at}}
                 .dump();
    }
    const std::vector<std::string> lines = comm.allgather_strings({line});
    for (size_t r = 0; r < lines.size(); ++r) {
      const size_t kr = round * ranks + r;
      if (kr >= open_cells.size()) continue;
      Cell& c = cells[open_cells[kr]];
      const nlohmann::json j = nlohmann::json::parse(lines[r]);
      c.done = true;
      c.episodes = j.at("episodes").get<int>();
      c.successes = j.at("successes").get<int>();
      c.decision_sum = j.at("decision_sum").get<double>();
      c.progress_sum = progress_of(j);
      if (writer) journal->append(j);
      ++computed;
      if (progress) {
        double all_s = std::chrono::duration<double>(Clock::now() - start).count();
        const Model& m = models[c.model];
        std::fprintf(stderr,
                     "%srobustness [%d/%d] %s case %d noise %s cm: success %.3f (%d/%d), mean "
                     "decisions %.1f; %.0f s left\n",
                     tty && r == 0 ? "\r" : "", static_cast<int>(kr) + 1, pending, m.name.c_str(),
                     c.case_id, c.noise.c_str(), static_cast<double>(c.successes) / c.episodes,
                     c.successes, c.episodes, c.decision_sum / c.episodes,
                     all_s / computed * static_cast<double>(pending - computed));
      }
    }
    if (writer) write_file_durably(dir / kCsv, csv_text(models, cells));
  }
  if (!writer) return nullptr;
  run_plot(o.python, script, o.out);
  return {{"cells", cells.size()},
          {"computed", computed},
          {"reused", reused},
          {"mpi_ranks", comm.size()},
          {"csv", (dir / kCsv).string()},
          {"png", (dir / "robustness.png").string()}};
}

}  // namespace ige::run
