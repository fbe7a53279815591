#pragma once
/// The PPO learner: the clipped loss of one sample and the update of one rollout (epochs x
/// minibatches of chunked gradients summed in chunk order -> grad-norm clip -> Adam). Nothing in
/// it depends on the thread count, so 1 and N threads give the same weights; split over MPI
/// ranks, R ranks give one process's.
#include <cstdint>
#include <span>
#include <vector>

#include "engine/comm.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "trainers/config.hpp"
#include "trainers/encoding.hpp"
#include "trainers/mlp.hpp"
#include "trainers/policy.hpp"
#include "trainers/rollout.hpp"

namespace ige::train {

/// One sample of a PPO minibatch: the actor's logits now, the action taken, its log-probability
/// when it was taken, its (normalised) advantage, the critic's value now and then, the return.
struct PpoSample {
  const float* logits = nullptr;
  int num_actions = 0;  ///< at most 64
  int action = 0;
  float old_logp = 0, adv = 0, value = 0, old_value = 0, ret = 0;
};

/// The parts of one sample's PPO loss that the update's diagnostics (UpdateStats) sum: read off
/// the loss's own computation, so asking for them changes none of its results.
struct PpoSampleTerms {
  float policy_loss = 0;  ///< max(-A r, -A clip(r, 1 - c, 1 + c))
  float entropy = 0;      ///< H(pi)
  float log_ratio = 0;    ///< log pi(a) - log pi_old(a)
  float ratio = 0;        ///< r = exp(log_ratio)
  float value_sq = 0;     ///< max((v - R)^2, (v_c - R)^2), or (v - R)^2 without value clipping
};

/// The clipped PPO loss of one sample with its entropy bonus and (clipped) value loss:
///   max(-A r, -A clip(r, 1 - c, 1 + c)) - ent H(pi) + vf / 2 max((v - R)^2, (v_c - R)^2),
/// r = pi(a) / pi_old(a), v_c = v_old + clip(v - v_old, -c, c) (value clipping when
/// `clip_value`). Writes d(loss)/d(logits) to `dlogits` (num_actions floats) and d(loss)/d(value)
/// to `dvalue`; returns the loss. The update scales both by 1 / minibatch size. `terms`, if not
/// null, gets the loss's parts.
float ppo_sample_loss(const PpoSample& s, float clip, float ent_coef, float vf_coef,
                      bool clip_value, float* dlogits, float* dvalue,
                      PpoSampleTerms* terms = nullptr);

/// The (clipped) value loss vf / 2 max((v - R)^2, (v_c - R)^2) of one value head alone (the
/// second head of PpoConfig::intrinsic_head); writes d(loss)/d(v) to `dvalue`, and to `value_sq`,
/// if not null, max((v - R)^2, (v_c - R)^2) (PpoSampleTerms::value_sq).
float ppo_value_loss(float value, float old_value, float ret, float clip, float vf_coef,
                     bool clip_value, float* dvalue, float* value_sq = nullptr);

/// Sums over an update's samples that UpdateStats' loss terms are means of (samples counted).
struct LossSums {
  double samples = 0, policy = 0, value_sq = 0, value_sq_intrinsic = 0, entropy = 0, kl = 0,
         clipped = 0;
  void add(const LossSums& o) {
    samples += o.samples, policy += o.policy, value_sq += o.value_sq;
    value_sq_intrinsic += o.value_sq_intrinsic;
    entropy += o.entropy, kl += o.kl, clipped += o.clipped;
  }
};

class PpoLearner {
 public:
  /// Updates `ac` (whose inputs `encoding` gives) with its own Adam per network.
  PpoLearner(const PpoConfig& ppo, ActorCritic& ac, ObservationEncoding& encoding, Executor& exec,
             int rollout_rows);

  /// One update from rollout `rollout` at learning rate `lr`: ppo.epochs passes, each over the
  /// rows shuffled with `rng` in ppo.minibatches minibatches; per minibatch the advantage is
  /// normalised (ppo.norm_adv), the gradient summed over fixed chunks of ppo.chunk_rows rows in
  /// chunk order (with `comm` of R > 1 ranks, a collective: the chunks shared out over the
  /// ranks), clipped to ppo.max_grad_norm and applied by Adam. With `want_stats`, loss_sums()
  /// gets UpdateStats' sums (each chunk's in double, the chunks in chunk order: under `comm` one
  /// allgather); they change none of the training.
  void update(const RolloutBuffer& rollout, float lr, Pcg32& rng, Comm* comm, bool want_stats);
  /// The sums of the last update made `want_stats`.
  const LossSums& loss_sums() const { return loss_sums_; }

  Adam& actor_adam() { return actor_adam_; }
  Adam& critic_adam() { return critic_adam_; }
  const Adam& actor_adam() const { return actor_adam_; }
  const Adam& critic_adam() const { return critic_adam_; }

 private:
  struct ChunkWork {
    MlpWork actor, critic;
    Mat dlogits, dvalues;  ///< d(loss)/d(output), already scaled by 1 / minibatch size
    LossSums sums;         ///< this chunk's samples (want_stats)
  };
  /// Every rank's chunk sums of this update, added in one process's order.
  void reduce_stats(Comm* comm);

  const PpoConfig& ppo_;
  ActorCritic& ac_;
  ObservationEncoding& encoding_;
  Executor& exec_;
  Adam actor_adam_, critic_adam_;
  std::vector<int> row_order_;  ///< the rollout's rows, shuffled every epoch
  FloatVec grad_;               ///< [actor | critic | the encoding's scratch]
  std::vector<FloatVec> chunk_grads_;
  std::vector<ChunkWork> chunks_;
  std::vector<LossSums> rank_chunk_sums_;  ///< this rank's chunks' sums, minibatch by minibatch
  std::vector<int> minibatch_chunks_;      ///< each minibatch's chunk count (over every rank)
  LossSums loss_sums_;
};

}  // namespace ige::train
