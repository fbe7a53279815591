#include "trainers/ratings.hpp"

#include <cstdlib>
#include <filesystem>
#include <utility>

#include "engine/error.hpp"

namespace ige::train {

std::unique_ptr<llm::RatingService> make_rating_service(const LlmConfig& c, const TaskInfo& task,
                                                        llm::TaskRules rules,
                                                        const std::string& dict_path, bool cot,
                                                        uint64_t seed, Comm* comm) {
  const auto style = cot ? llm::PromptStyle::kChainOfThought : llm::PromptStyle::kDirect;
  if (comm && !comm->root()) {
    // Another rank of a split run: no rater, no file; the root answers (share_over).
    auto svc = std::make_unique<llm::RatingService>(task, style, nullptr, "");
    svc->share_over(*comm);
    return svc;
  }
  std::unique_ptr<llm::Rater> rater;
  if (c.backend == "rules") {
    llm::RuleErrors e;
    e.model = c.error_model;
    e.rate = c.error_rate;
    e.jitter = c.jitter;
    rater = llm::make_rules_rater(std::move(rules), e, seed);
  } else if (c.backend == "openai") {
    llm::OpenAiOptions o;
    o.base_url = c.url;
    o.ca_file = c.ca_file;
    o.model = c.model;
    const char* key = std::getenv("OPENAI_API_KEY");
    o.api_key = key ? key : "";
    o.timeout_s = c.timeout_s;
    o.temperature = c.temperature;
    o.max_retries = c.retries;
    o.max_in_flight = c.max_in_flight;
    o.backoff_s = c.backoff_s;
    rater = llm::make_openai_rater(o);
  } else if (c.backend == "replay") {
    if (dict_path.empty() || !std::filesystem::exists(dict_path))
      throw UsageError("--dictionary: --llm replay needs an existing dictionary file" +
                       (dict_path.empty() ? std::string() : " ('" + dict_path + "' is missing)"));
  } else {
    throw UsageError("--llm: unknown backend '" + c.backend + "'; allowed: rules, openai, replay");
  }
  auto svc = std::make_unique<llm::RatingService>(task, style, std::move(rater), dict_path);
  if (comm) svc->share_over(*comm);
  return svc;
}

}  // namespace ige::train
