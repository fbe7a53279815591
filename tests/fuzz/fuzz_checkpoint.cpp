// Fuzz target: the checkpoint loader (trainers/checkpoint.hpp, DIR/checkpoint/policy.json) on any
// bytes, then one forward pass of what it loaded. Bad input must be a UsageError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "engine/error.hpp"
#include "trainers/checkpoint.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    ige::train::CheckpointInfo info;
    ige::train::ActorCritic ac = ige::train::parse_checkpoint(text, "fuzz.json", &info);
    std::vector<float> raw(static_cast<size_t>(ac.obs_dim), 0.5f), out(raw.size());
    ac.normalize(raw, 1, out);
  } catch (const ige::UsageError&) {
  }
  return 0;
}
