#include "trainers/learner.hpp"

#include <algorithm>
#include <cmath>

#include "engine/error.hpp"
#include "trainers/chunked.hpp"

namespace ige::train {

float ppo_value_loss(float vn, float vo, float r, float clip, float vf_coef, bool clip_value,
                     float* dvalue, float* value_sq) {
  float vloss = (vn - r) * (vn - r), dvi = vn - r;
  if (clip_value) {
    const float vc = vo + std::clamp(vn - vo, -clip, clip);
    if ((vc - r) * (vc - r) > vloss) {
      vloss = (vc - r) * (vc - r);
      dvi = 0;  // larger only where vn is past the clip range, where vc is flat in vn
    }
  }
  *dvalue = vf_coef * dvi;
  if (value_sq) *value_sq = vloss;
  return 0.5f * vf_coef * vloss;
}

float ppo_sample_loss(const PpoSample& s, float clip, float ent_coef, float vf_coef,
                      bool clip_value, float* dlogits, float* dvalue, PpoSampleTerms* terms) {
  const int a = s.num_actions;
  IGE_ASSERT(a >= 1 && a <= 64, "ppo_sample_loss takes 1 to 64 actions");
  float mx = s.logits[0];
  for (int j = 1; j < a; ++j) mx = std::max(mx, s.logits[j]);
  float p[64], lp[64], sum = 0;
  for (int j = 0; j < a; ++j) sum += (p[j] = std::exp(s.logits[j] - mx));
  const float lse = std::log(sum);
  float h = 0;
  for (int j = 0; j < a; ++j) {
    p[j] /= sum;
    lp[j] = s.logits[j] - mx - lse;
    h -= p[j] * lp[j];
  }
  const float adv = s.adv;
  const float log_ratio = lp[s.action] - s.old_logp;
  const float ratio = std::exp(log_ratio);
  const float l1 = -adv * ratio, l2 = -adv * std::clamp(ratio, 1 - clip, 1 + clip);
  // The max picks l1 unless the clipped term is larger, where the ratio is past the clip range
  // and l2 is flat in it.
  const float dlp = l1 >= l2 ? -adv * ratio : 0.0f;
  for (int j = 0; j < a; ++j) {
    dlogits[j] = dlp * ((j == s.action ? 1.0f : 0.0f) - p[j]);
    dlogits[j] += ent_coef * p[j] * (lp[j] + h);  // d(-ent * H)/d logit_j
  }
  const float vl = ppo_value_loss(s.value, s.old_value, s.ret, clip, vf_coef, clip_value, dvalue,
                                  terms ? &terms->value_sq : nullptr);
  if (terms) {
    terms->policy_loss = std::max(l1, l2);
    terms->entropy = h;
    terms->log_ratio = log_ratio;
    terms->ratio = ratio;
  }
  return std::max(l1, l2) - ent_coef * h + vl;
}

PpoLearner::PpoLearner(const PpoConfig& ppo, ActorCritic& ac, ObservationEncoding& encoding,
                       Executor& exec, int rollout_rows)
    : ppo_(ppo),
      ac_(ac),
      encoding_(encoding),
      exec_(exec),
      actor_adam_(ac.actor.num_params()),
      critic_adam_(ac.critic.num_params()),
      row_order_(static_cast<size_t>(rollout_rows)),
      grad_(ac.actor.num_params() + ac.critic.num_params() + encoding.gradient_scratch()) {}

void PpoLearner::update(const RolloutBuffer& b, float lr, Pcg32& rng, Comm* comm, bool want_stats) {
  const int rows = b.rows();
  const int mbs = ppo_.minibatches, chunk = ppo_.chunk_rows;
  const int num_actions = b.num_actions, heads = b.value_heads;
  const size_t na = ac_.actor.num_params(), nc = ac_.critic.num_params();
  const float clip = static_cast<float>(ppo_.clip);
  const float ent = static_cast<float>(ppo_.ent_coef), vf = static_cast<float>(ppo_.vf_coef);
  for (int i = 0; i < rows; ++i) row_order_[static_cast<size_t>(i)] = i;
  const bool split = comm && comm->size() > 1;
  rank_chunk_sums_.clear(), minibatch_chunks_.clear();
  for (int epoch = 0; epoch < ppo_.epochs; ++epoch) {
    shuffle_indices(row_order_, rng);
    for (int mb = 0; mb < mbs; ++mb) {
      const int lo = static_cast<int>(static_cast<int64_t>(rows) * mb / mbs);
      const int hi = static_cast<int>(static_cast<int64_t>(rows) * (mb + 1) / mbs);
      const int m = hi - lo;
      if (m <= 0) continue;
      auto adv_of = [&](int j) {
        return b.advantages[static_cast<size_t>(row_order_[static_cast<size_t>(j)])];
      };
      double mean = 0, sq = 0;
      for (int j = lo; j < hi; ++j) mean += adv_of(j);
      mean /= m;
      for (int j = lo; j < hi; ++j) {
        double e = adv_of(j) - mean;
        sq += e * e;
      }
      const float amean = ppo_.norm_adv ? static_cast<float>(mean) : 0.0f;
      const float ainv = ppo_.norm_adv
                             ? static_cast<float>(1.0 / (std::sqrt(sq / std::max(1, m - 1)) + 1e-8))
                             : 1.0f;
      const float inv_m = 1.0f / static_cast<float>(m);
      const size_t chunks = static_cast<size_t>((m + chunk - 1) / chunk);
      if (chunks_.size() < chunks) chunks_.resize(chunks);
      encoding_.begin_minibatch(ac_, chunks);
      chunked_grad(
          exec_, m, chunk, chunk_grads_, grad_,
          [&](int c, int b0, int n, std::span<float> chunk_grad) {
            ChunkWork& w = chunks_[static_cast<size_t>(c)];
            w.sums = LossSums{};
            const std::span<const int> rows_of_chunk =
                std::span<const int>(row_order_)
                    .subspan(static_cast<size_t>(lo + b0), static_cast<size_t>(n));
            encoding_.forward_rows(ac_, c, rows_of_chunk, w.actor, w.critic);
            const Mat& logits = w.actor.h.back();
            const Mat& v = w.critic.h.back();
            w.dlogits.resize(n, num_actions);
            w.dvalues.resize(n, heads);
            for (int i = 0; i < n; ++i) {
              const size_t k = static_cast<size_t>(rows_of_chunk[static_cast<size_t>(i)]);
              PpoSample smp;
              smp.logits = logits.row(i).data();  // row-major: the row's logits are contiguous
              smp.num_actions = num_actions;
              smp.action = b.actions[k];
              smp.old_logp = b.log_probs[k];
              smp.adv = (b.advantages[k] - amean) * ainv;
              const size_t kv = k * static_cast<size_t>(heads);
              smp.value = v(i, 0);
              smp.old_value = b.values[kv];
              smp.ret = b.returns[kv];
              float* dl = w.dlogits.row(i).data();
              float dv = 0;
              PpoSampleTerms terms;
              ppo_sample_loss(smp, clip, ent, vf, ppo_.clip_value, dl, &dv,
                              want_stats ? &terms : nullptr);
              for (int j = 0; j < num_actions; ++j) dl[j] *= inv_m;
              w.dvalues(i, 0) = dv * inv_m;
              float value_sq_intrinsic = 0;
              if (heads == 2) {
                ppo_value_loss(v(i, 1), b.values[kv + 1], b.returns[kv + 1], clip, vf,
                               ppo_.clip_value, &dv, want_stats ? &value_sq_intrinsic : nullptr);
                w.dvalues(i, 1) = dv * inv_m;
              }
              if (want_stats) {
                LossSums& st = w.sums;
                st.samples += 1;
                st.policy += terms.policy_loss;
                st.value_sq += terms.value_sq;
                st.value_sq_intrinsic += value_sq_intrinsic;
                st.entropy += terms.entropy;
                st.kl += (static_cast<double>(terms.ratio) - 1.0) - terms.log_ratio;
                st.clipped += std::abs(terms.ratio - 1.0f) > clip ? 1 : 0;
              }
            }
            encoding_.backward_rows(ac_, c, w.actor, w.critic, w.dlogits, w.dvalues, chunk_grad);
          },
          comm, encoding_.sparse_blocks(),
          [&](std::span<float> acc, int c) {
            const ChunkWork& w = chunks_[static_cast<size_t>(c)];
            encoding_.add_sparse(ac_, c, w.actor, w.critic, acc);
          });
      if (want_stats) {
        // The chunks chunked_grad gave this rank, in chunk order.
        const int cs = static_cast<int>(chunks);
        const int c0 = split ? comm->first(comm->rank(), cs) : 0;
        const int c1 = split ? comm->first(comm->rank() + 1, cs) : cs;
        for (int c = c0; c < c1; ++c)
          rank_chunk_sums_.push_back(chunks_[static_cast<size_t>(c)].sums);
        minibatch_chunks_.push_back(cs);
      }
      encoding_.finish_gradient(ac_, grad_);
      const std::span<float> params_grad = std::span<float>(grad_).first(na + nc);
      // Every parameter, less those the encoding knows to be 0 in the gradient and Adam's
      // moments (one-hot rows: the layer-0 rows of no column seen).
      const ActiveParams& active = encoding_.active_params();
      const double norm = l2_norm(params_grad, active.gradient);
      if (ppo_.max_grad_norm > 0 && norm > ppo_.max_grad_norm) {
        float s = static_cast<float>(ppo_.max_grad_norm / (norm + 1e-6));
        for (const auto& [lo_k, hi_k] : active.gradient)
          for (size_t k = lo_k; k < hi_k; ++k) params_grad[k] *= s;
      }
      actor_adam_.step(ac_.actor.params(), params_grad.first(na), lr, active.actor);
      critic_adam_.step(ac_.critic.params(), params_grad.subspan(na), lr, active.critic);
    }
  }
  if (want_stats) reduce_stats(split ? comm : nullptr);
}

void PpoLearner::reduce_stats(Comm* comm) {
  // The chunk sums of every minibatch in chunk order: one process's order on any threads, and
  // under MPI too (rank r holds chunks [first(r, C), first(r + 1, C)) of each minibatch).
  loss_sums_ = LossSums{};
  if (!comm) {
    for (const LossSums& c : rank_chunk_sums_) loss_sums_.add(c);
    return;
  }
  const int ranks = comm->size();
  std::vector<size_t> count(static_cast<size_t>(ranks), 0), at(static_cast<size_t>(ranks), 0);
  for (int r = 0; r < ranks; ++r)
    for (int cs : minibatch_chunks_)
      count[static_cast<size_t>(r)] +=
          static_cast<size_t>(comm->first(r + 1, cs) - comm->first(r, cs));
  IGE_ASSERT(count[static_cast<size_t>(comm->rank())] == rank_chunk_sums_.size(),
             "update statistics: chunk count mismatch");
  size_t total = 0;
  for (int r = 0; r < ranks; ++r)
    at[static_cast<size_t>(r)] = total, total += count[static_cast<size_t>(r)];
  std::vector<LossSums> all(total);
  {
    Comm::Kind kind(*comm, "stats");
    comm->allgather<LossSums>(rank_chunk_sums_, all, count);
  }
  for (int cs : minibatch_chunks_)
    for (int r = 0; r < ranks; ++r)
      for (int c = comm->first(r, cs); c < comm->first(r + 1, cs); ++c)
        loss_sums_.add(all[at[static_cast<size_t>(r)]++]);
}

}  // namespace ige::train
