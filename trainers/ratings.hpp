#pragma once
/// Making the LLM rating service from the config: the rater backend (`rules`, `openai` with its
/// key from OPENAI_API_KEY, or `replay`) in front of the SQLite dictionary.
#include <memory>
#include <string>

#include "engine/vecenv.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/config.hpp"

namespace ige::train {

/// `rules`: the scene's offline rater (SceneInfo::rules) for `--llm rules`, empty when it has
/// none. `cot` picks the chain-of-thought prompts. Throws UsageError for a missing key or URL, and
/// for replay without a dictionary file. With `comm` (a run split over MPI ranks; a collective),
/// the root makes the rater and opens the dictionary and the other ranks neither, sharing the
/// root's (RatingService::share_over).
std::unique_ptr<llm::RatingService> make_rating_service(const LlmConfig& c, const TaskInfo& task,
                                                        llm::TaskRules rules,
                                                        const std::string& dictionary_path,
                                                        bool cot, uint64_t seed,
                                                        Comm* comm = nullptr);

}  // namespace ige::train
