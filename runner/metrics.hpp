#pragma once
/// The named metrics of a run and the files that hold them:
///   metrics.csv  one row per evaluation (train::MetricsRow), kMetricsColumns
///   updates.csv  one row per PPO update (train::UpdateStats): losses, entropy, KL, clip fraction,
///                explained variance, learning rate, SPS, training episodes (kUpdateColumns)
/// Each schema writes its header and rows, and CsvTable reads any of these files back by column
/// name, so no reader depends on a column's position (older runs that lack a column read it as
/// empty).
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "trainers/ppo.hpp"

namespace ige::run {

/// metrics.csv's columns, in file order.
const std::vector<std::string>& metrics_columns();
std::string metrics_header();                          ///< the header line, with its newline
std::string metrics_line(const train::MetricsRow& r);  ///< one row, with its newline
/// One evaluation row as a dict of the schema's names (Python's progress callback; NaN fields,
/// the sampled evaluation when it is off, are null).
nlohmann::json metrics_json(const train::MetricsRow& r);

/// updates.csv's columns, in file order.
const std::vector<std::string>& update_columns();
std::string updates_header();
std::string update_line(const train::UpdateStats& s);
nlohmann::json update_json(const train::UpdateStats& s);

/// A CSV file with a header line, read whole; cells by column name.
class CsvTable {
 public:
  /// Throws RuntimeFailure naming the file when it cannot be read or has no header.
  static CsvTable read(const std::string& path);
  static CsvTable parse(const std::string& text, const std::string& name);
  size_t rows() const { return rows_.size(); }
  bool has(const std::string& column) const { return index_.count(column) > 0; }
  /// The cell's text, "" when the column is missing or the row is short.
  const std::string& text(size_t row, const std::string& column) const;
  /// The cell as a number; nullopt when empty or not a number.
  std::optional<double> number(size_t row, const std::string& column) const;

 private:
  std::map<std::string, size_t> index_;
  std::vector<std::vector<std::string>> rows_;
};

}  // namespace ige::run
