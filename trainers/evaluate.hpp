#pragma once
/// Evaluation: every env of an eval env runs one episode, extrinsic reward only, with the
/// policy's greedy or sampled actions (or any chooser's, as the LLM-argmax policy's).
#include <cstdint>
#include <functional>
#include <span>

#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "trainers/metrics.hpp"
#include "trainers/policy.hpp"

namespace ige::train {

/// Every env of `env` runs one episode from reset(seed), extrinsic reward only; `choose` fills
/// one action per env for the current state. An episode that outruns the task's longest counts
/// with the return it had (no success). Shared by the greedy and the LLM-argmax evaluations.
EvalResult evaluate_episodes(VecEnv& env, uint64_t seed,
                             const std::function<void(std::span<int32_t>)>& choose);

/// Greedy evaluation: every eval env runs one episode (argmax actions, extrinsic reward only).
EvalResult evaluate_greedy(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                           int chunk_rows);

/// Sampled evaluation: the episodes of evaluate_greedy (same seed, same starts), each env's
/// actions drawn from the softmax with its own stream (seed, env index), so the result does not
/// depend on the thread count.
EvalResult evaluate_sampled(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                            int chunk_rows);

}  // namespace ige::train
