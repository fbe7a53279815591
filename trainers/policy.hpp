#pragma once
/// The actor-critic: two MLPs (actor -> action logits, critic -> one value per head) over
/// normalised observations, and the observation normaliser. Batched and chunked: rows are cut into
/// fixed chunks of `chunk_rows` whatever the thread count, so every number is the same on 1 or N
/// threads.
#include <algorithm>
#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "engine/comm.hpp"
#include "engine/executor.hpp"
#include "trainers/mlp.hpp"

namespace ige::train {

struct ActorCritic {
  Mlp actor, critic;
  RunningMeanStd obs_rms;
  bool norm_obs = true;
  float obs_clip = 5;
  int obs_dim = 0, num_actions = 0;
  /// Critic outputs: 1 (the return of the summed reward), or 2 (head 0 the extrinsic return,
  /// head 1 the intrinsic one, each with its own discount: Burda et al. 2018's two heads).
  int value_heads = 1;

  ActorCritic() = default;
  ActorCritic(int obs_dim, int num_actions, const std::vector<int>& hidden, bool norm_obs,
              float obs_clip, int value_heads = 1);
  /// Orthogonal init: gain sqrt(2) hidden, 0.01 on the policy head, 1 on the value head.
  void init(uint64_t seed);
  /// Normalised observations (or a copy when norm_obs is off).
  void normalize(std::span<const float> raw, size_t rows, std::span<float> out) const;
};

/// Per-chunk workspaces for batched forwards.
struct ForwardWork {
  std::vector<MlpWork> actor, critic;
};

/// logits [rows x A] and values [rows x value_heads] of normalised `obs` [rows x D], chunked.
/// With `comm` of R > 1 ranks (a collective: every rank passes the same obs), rank r computes a
/// contiguous block of the chunks and every rank gets every row: each row's output comes from
/// the same fixed chunk GEMM as in one process, so the numbers are one process's.
void forward_batch(const ActorCritic& ac, std::span<const float> obs, int rows, int chunk_rows,
                   Executor& exec, ForwardWork& work, std::span<float> logits,
                   std::span<float> values, bool want_values = true, Comm* comm = nullptr);

/// forward_batch of the one-hot rows x stands for (Mlp::forward_one_hot; x.base holds the
/// normalised rows of its groups).
void forward_batch(const ActorCritic& ac, const OneHotRows& x, int chunk_rows, Executor& exec,
                   ForwardWork& work, std::span<float> logits, std::span<float> values,
                   bool want_values = true, Comm* comm = nullptr);

/// Samples from softmax(logits[0..a)) with u uniform in [0, 1) (a <= 64); returns the action and
/// its log-probability.
inline int sample_softmax(const float* l, int a, float u, float* logp) {
  float mx = l[0];
  for (int k = 1; k < a; ++k) mx = std::max(mx, l[k]);
  float p[64], sum = 0;
  for (int k = 0; k < a; ++k) sum += (p[k] = std::exp(l[k] - mx));
  float target = u * sum, acc = 0;
  int pick = a - 1;
  for (int k = 0; k < a; ++k) {
    acc += p[k];
    if (target < acc) {
      pick = k;
      break;
    }
  }
  *logp = l[pick] - mx - std::log(sum);
  return pick;
}

/// The argmax action of each row of logits (first maximum on ties).
void greedy_actions(std::span<const float> logits, int rows, int num_actions,
                    std::span<int32_t> out);

}  // namespace ige::train
