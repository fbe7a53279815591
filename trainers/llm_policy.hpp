#pragma once
/// The LLM as the policy (the paper's "LLM" and "LLM CoT" baselines): in each state take the
/// argmax of D(s, .), ties broken at random (per-env streams), no training.
#include <cstdint>

#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "trainers/evaluate.hpp"

namespace ige::llm {
class RatingService;
}

namespace ige::train {

/// One episode per env of `env`; a state with no rating (replay miss) picks uniformly.
EvalResult evaluate_llm_argmax(VecEnv& env, llm::RatingService& ratings, uint64_t seed,
                               Executor& exec);

}  // namespace ige::train
