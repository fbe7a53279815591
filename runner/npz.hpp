#pragma once
/// A trained policy's weights as a NumPy .npz archive (numpy.load reads it; no ige needed):
/// DIR/checkpoint/policy.npz beside policy.json, written with every checkpoint. Arrays:
///   actor_w{l}  float32 [in x out] of layer l, actor_b{l} float32 [out] (l = 0 .. L-1),
///   critic_w{l}, critic_b{l} the same for the critic (out = value heads),
///   obs_mean, obs_var  float64 [obs_dim], obs_clip float32 [], norm_obs bool [].
/// The policy: z = clip((obs - obs_mean) / sqrt(obs_var + 1e-8), -obs_clip, obs_clip) when
/// norm_obs (else z = obs), h = tanh(h @ w + b) for every layer but the last, which is linear:
/// the logits; softmax(logits) are the action probabilities.
#include <string>

#include "trainers/policy.hpp"

namespace ige::run {

/// Writes `ac` to `path` crash-safe (a temporary file, synced, renamed over `path`). Throws
/// RuntimeFailure naming the file.
void write_policy_npz(const std::string& path, const train::ActorCritic& ac);

}  // namespace ige::run
