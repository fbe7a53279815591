#include "runner/metrics.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "engine/durable_file.hpp"
#include "engine/error.hpp"

namespace ige::run {

namespace {

std::string header_of(const std::vector<std::string>& cols) {
  std::string h;
  for (const auto& c : cols) {
    if (!h.empty()) h += ',';
    h += c;
  }
  return h + "\n";
}

// printf into a string.
template <class... A>
std::string fmt(const char* f, A... a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, a...);
  return buf;
}

// A value that may be missing (NaN): "" in the CSV, null in JSON.
std::string maybe(double v, const char* f) {
  return std::isnan(v) ? std::string() : fmt(f, v);
}
nlohmann::json maybe_json(double v) {
  return std::isnan(v) ? nlohmann::json() : nlohmann::json(v);
}

}  // namespace

const std::vector<std::string>& metrics_columns() {
  static const std::vector<std::string> cols{
      "env_steps",          "wall_s",       "sps",
      "eval_return",        "eval_success", "train_return",
      "intrinsic_mean",     "w_i",          "llm_queries",
      "dict_hits",          "dict_size",    "eval_return_sample",
      "eval_success_sample"};
  return cols;
}

std::string metrics_header() {
  return header_of(metrics_columns());
}

std::string metrics_line(const train::MetricsRow& r) {
  std::string s = fmt("%lld", static_cast<long long>(r.env_steps));
  s += ',';
  s += fmt("%.3f", r.wall_s);
  s += ',';
  s += fmt("%.1f", r.sps);
  s += ',';
  s += fmt("%.6f", r.eval_return);
  s += ',';
  s += fmt("%.6f", r.eval_success);
  s += ',';
  s += fmt("%.6f", r.train_return);
  s += ',';
  s += fmt("%.6g", r.intrinsic_mean);
  s += ',';
  s += fmt("%.6f", r.w_i);
  s += ',';
  s += fmt("%lld", static_cast<long long>(r.llm_queries));
  s += ',';
  s += fmt("%lld", static_cast<long long>(r.dict_hits));
  s += ',';
  s += fmt("%lld", static_cast<long long>(r.dict_size));
  // Not evaluated (--eval-sample false): empty fields.
  s += ',';
  s += maybe(r.eval_return_sample, "%.6f");
  s += ',';
  s += maybe(r.eval_success_sample, "%.6f");
  return s + "\n";
}

nlohmann::json metrics_json(const train::MetricsRow& r) {
  return {{"env_steps", r.env_steps},
          {"wall_s", r.wall_s},
          {"sps", r.sps},
          {"eval_return", r.eval_return},
          {"eval_success", r.eval_success},
          {"train_return", r.train_return},
          {"intrinsic_mean", r.intrinsic_mean},
          {"w_i", r.w_i},
          {"llm_queries", r.llm_queries},
          {"dict_hits", r.dict_hits},
          {"dict_size", r.dict_size},
          {"eval_return_sample", maybe_json(r.eval_return_sample)},
          {"eval_success_sample", maybe_json(r.eval_success_sample)}};
}

const std::vector<std::string>& update_columns() {
  static const std::vector<std::string> cols{
      "update",  "env_steps", "policy_loss",    "value_loss",         "value_loss_intrinsic",
      "entropy", "approx_kl", "clip_fraction",  "explained_variance", "learning_rate",
      "sps",     "episodes",  "episode_return", "episode_length"};
  return cols;
}

std::string updates_header() {
  return header_of(update_columns());
}

std::string update_line(const train::UpdateStats& u) {
  std::string s = fmt("%lld", static_cast<long long>(u.update));
  s += ',';
  s += fmt("%lld", static_cast<long long>(u.env_steps));
  s += ',';
  s += maybe(u.policy_loss, "%.7g");
  s += ',';
  s += maybe(u.value_loss, "%.7g");
  s += ',';
  s += maybe(u.value_loss_intrinsic, "%.7g");
  s += ',';
  s += maybe(u.entropy, "%.7g");
  s += ',';
  s += maybe(u.approx_kl, "%.7g");
  s += ',';
  s += maybe(u.clip_fraction, "%.7g");
  s += ',';
  s += maybe(u.explained_variance, "%.7g");
  s += ',';
  s += maybe(u.learning_rate, "%.7g");
  s += ',';
  s += fmt("%.1f", u.sps);
  s += ',';
  s += fmt("%lld", static_cast<long long>(u.episodes));
  s += ',';
  s += maybe(u.episode_return, "%.7g");
  s += ',';
  s += maybe(u.episode_length, "%.7g");
  return s + "\n";
}

nlohmann::json update_json(const train::UpdateStats& u) {
  return {{"update", u.update},
          {"env_steps", u.env_steps},
          {"policy_loss", maybe_json(u.policy_loss)},
          {"value_loss", maybe_json(u.value_loss)},
          {"value_loss_intrinsic", maybe_json(u.value_loss_intrinsic)},
          {"entropy", maybe_json(u.entropy)},
          {"approx_kl", maybe_json(u.approx_kl)},
          {"clip_fraction", maybe_json(u.clip_fraction)},
          {"explained_variance", maybe_json(u.explained_variance)},
          {"learning_rate", maybe_json(u.learning_rate)},
          {"sps", u.sps},
          {"episodes", u.episodes},
          {"episode_return", maybe_json(u.episode_return)},
          {"episode_length", maybe_json(u.episode_length)}};
}

CsvTable CsvTable::read(const std::string& path) {
  std::string text;
  if (!read_whole_file(path, text)) throw RuntimeFailure("cannot read " + path);
  return parse(text, path);
}

CsvTable CsvTable::parse(const std::string& text, const std::string& name) {
  CsvTable t;
  std::stringstream in(text);
  std::string line;
  auto cells = [](const std::string& l) {
    std::vector<std::string> out;
    std::string x;
    std::stringstream s(l);
    while (std::getline(s, x, ',')) out.push_back(x);
    if (!l.empty() && l.back() == ',') out.emplace_back();
    return out;
  };
  if (!std::getline(in, line) || line.empty()) throw RuntimeFailure(name + " has no header line");
  const auto head = cells(line);
  for (size_t i = 0; i < head.size(); ++i) t.index_[head[i]] = i;
  while (std::getline(in, line))
    if (!line.empty()) t.rows_.push_back(cells(line));
  return t;
}

const std::string& CsvTable::text(size_t row, const std::string& column) const {
  static const std::string empty;
  auto it = index_.find(column);
  if (it == index_.end() || row >= rows_.size() || it->second >= rows_[row].size()) return empty;
  return rows_[row][it->second];
}

std::optional<double> CsvTable::number(size_t row, const std::string& column) const {
  const std::string& s = text(row, column);
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (*end) return std::nullopt;
  return v;
}

}  // namespace ige::run
