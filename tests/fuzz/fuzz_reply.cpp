// Fuzz target: the LLM reply parser (systems/llm/reply.hpp) on any bytes as the model's reply.
// A reply is accepted only with one rating in [0, 1] per action; anything else is an error
// message, never a crash.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "systems/llm/reply.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<std::string> kActions = {"left", "right", "Pull", "PickDrop", "Button"};
  const std::string reply(reinterpret_cast<const char*>(data), size);
  const ige::llm::ParsedReply r = ige::llm::parse_reply(reply, kActions);
  if (r.ok) {
    if (r.ratings.size() != kActions.size()) std::abort();
    for (float x : r.ratings)
      if (!(x >= 0.0f && x <= 1.0f)) std::abort();
  } else if (r.error.empty()) {
    std::abort();  // a rejection says why
  }
  return 0;
}
