#include "runner/metrics.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "engine/durable_file.hpp"
#include "engine/error.hpp"

namespace ige::run {

namespace {

// One column of a schema: its name, its value in a row, and how the CSV writes it ("%lld": an
// integer, also in JSON). A NaN value (not measured) is an empty CSV field and a JSON null.
template <class Row>
struct Column {
  const char* name;
  double (*get)(const Row&);
  const char* format;
};

// metrics.csv, in file order.
const Column<train::MetricsRow> kMetrics[] = {
    {"env_steps", [](const train::MetricsRow& r) { return double(r.env_steps); }, "%lld"},
    {"wall_s", [](const train::MetricsRow& r) { return r.wall_s; }, "%.3f"},
    {"sps", [](const train::MetricsRow& r) { return r.sps; }, "%.1f"},
    {"eval_return", [](const train::MetricsRow& r) { return r.eval_return; }, "%.6f"},
    {"eval_success", [](const train::MetricsRow& r) { return r.eval_success; }, "%.6f"},
    {"train_return", [](const train::MetricsRow& r) { return r.train_return; }, "%.6f"},
    {"intrinsic_mean", [](const train::MetricsRow& r) { return r.intrinsic_mean; }, "%.6g"},
    {"w_i", [](const train::MetricsRow& r) { return r.w_i; }, "%.6f"},
    {"llm_queries", [](const train::MetricsRow& r) { return double(r.llm_queries); }, "%lld"},
    {"dict_hits", [](const train::MetricsRow& r) { return double(r.dict_hits); }, "%lld"},
    {"dict_size", [](const train::MetricsRow& r) { return double(r.dict_size); }, "%lld"},
    // NaN when not evaluated (--eval-sample false).
    {"eval_return_sample", [](const train::MetricsRow& r) { return r.eval_return_sample; }, "%.6f"},
    {"eval_success_sample", [](const train::MetricsRow& r) { return r.eval_success_sample; },
     "%.6f"},
    // Partial progress (VecEnv::progress); NaN (empty) for a scene without it.
    {"eval_progress", [](const train::MetricsRow& r) { return r.eval_progress; }, "%.6f"},
    {"eval_progress_sample", [](const train::MetricsRow& r) { return r.eval_progress_sample; },
     "%.6f"},
};

// updates.csv, in file order.
const Column<train::UpdateStats> kUpdates[] = {
    {"update", [](const train::UpdateStats& u) { return double(u.update); }, "%lld"},
    {"env_steps", [](const train::UpdateStats& u) { return double(u.env_steps); }, "%lld"},
    {"policy_loss", [](const train::UpdateStats& u) { return u.policy_loss; }, "%.7g"},
    {"value_loss", [](const train::UpdateStats& u) { return u.value_loss; }, "%.7g"},
    {"value_loss_intrinsic", [](const train::UpdateStats& u) { return u.value_loss_intrinsic; },
     "%.7g"},
    {"entropy", [](const train::UpdateStats& u) { return u.entropy; }, "%.7g"},
    {"approx_kl", [](const train::UpdateStats& u) { return u.approx_kl; }, "%.7g"},
    {"clip_fraction", [](const train::UpdateStats& u) { return u.clip_fraction; }, "%.7g"},
    {"explained_variance", [](const train::UpdateStats& u) { return u.explained_variance; },
     "%.7g"},
    {"learning_rate", [](const train::UpdateStats& u) { return u.learning_rate; }, "%.7g"},
    {"sps", [](const train::UpdateStats& u) { return u.sps; }, "%.1f"},
    {"episodes", [](const train::UpdateStats& u) { return double(u.episodes); }, "%lld"},
    {"episode_return", [](const train::UpdateStats& u) { return u.episode_return; }, "%.7g"},
    {"episode_length", [](const train::UpdateStats& u) { return u.episode_length; }, "%.7g"},
};

bool integer(const char* format) {
  return format[1] == 'l';  // "%lld"
}

template <class Row, size_t N>
std::vector<std::string> names(const Column<Row> (&cols)[N]) {
  std::vector<std::string> out;
  for (const auto& c : cols) out.push_back(c.name);
  return out;
}

std::string header_of(const std::vector<std::string>& cols) {
  std::string h;
  for (const auto& c : cols) {
    if (!h.empty()) h += ',';
    h += c;
  }
  return h + "\n";
}

template <class Row, size_t N>
std::string line_of(const Column<Row> (&cols)[N], const Row& r) {
  std::string s;
  char buf[64];
  for (const auto& c : cols) {
    if (&c != cols) s += ',';
    const double v = c.get(r);
    if (std::isnan(v)) continue;  // not measured: an empty field
    if (integer(c.format))
      std::snprintf(buf, sizeof buf, c.format, static_cast<long long>(v));
    else
      std::snprintf(buf, sizeof buf, c.format, v);
    s += buf;
  }
  return s + "\n";
}

template <class Row, size_t N>
nlohmann::json json_of(const Column<Row> (&cols)[N], const Row& r) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& c : cols) {
    const double v = c.get(r);
    if (std::isnan(v))
      j[c.name] = nullptr;
    else if (integer(c.format))
      j[c.name] = static_cast<int64_t>(v);
    else
      j[c.name] = v;
  }
  return j;
}

}  // namespace

const std::vector<std::string>& metrics_columns() {
  static const std::vector<std::string> cols = names(kMetrics);
  return cols;
}

std::string metrics_header() {
  return header_of(metrics_columns());
}

std::string metrics_line(const train::MetricsRow& r) {
  return line_of(kMetrics, r);
}

nlohmann::json metrics_json(const train::MetricsRow& r) {
  return json_of(kMetrics, r);
}

const std::vector<std::string>& update_columns() {
  static const std::vector<std::string> cols = names(kUpdates);
  return cols;
}

std::string updates_header() {
  return header_of(update_columns());
}

std::string update_line(const train::UpdateStats& u) {
  return line_of(kUpdates, u);
}

nlohmann::json update_json(const train::UpdateStats& u) {
  return json_of(kUpdates, u);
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
