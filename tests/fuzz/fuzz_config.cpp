// Fuzz target: a training config (`ige train --config FILE`, a run's config.json): JSON parsing,
// upgrade_run_config, from_json and validate on any bytes. Bad input must be a UsageError.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/error.hpp"
#include "trainers/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) return 0;
  try {
    if (j.is_object() && j.contains("train")) j = ige::train::upgrade_run_config(j["train"]);
    ige::train::TrainConfig c;
    ige::train::from_json(j, c);
    ige::train::validate(c);
    (void)ige::train::without_unread_keys(ige::train::to_json(c));
  } catch (const ige::UsageError&) {
  }
  return 0;
}
