#include "trainers/policy.hpp"

#include <cmath>

namespace ige::train {

ActorCritic::ActorCritic(int od, int na, const std::vector<int>& hidden, bool nobs, float clip,
                         int heads)
    : obs_rms(static_cast<size_t>(od)),
      norm_obs(nobs),
      obs_clip(clip),
      obs_dim(od),
      num_actions(na),
      value_heads(heads) {
  std::vector<int> a{od}, c{od};
  for (int h : hidden) a.push_back(h), c.push_back(h);
  a.push_back(na), c.push_back(heads);
  actor = Mlp(a);
  critic = Mlp(c);
}

void ActorCritic::init(uint64_t seed) {
  Pcg32 ra = Pcg32::from(seed, 0xAC7042), rc = Pcg32::from(seed, 0xC217C);
  actor.init_orthogonal(ra, std::sqrt(2.0f), 0.01f);
  critic.init_orthogonal(rc, std::sqrt(2.0f), 1.0f);
}

void ActorCritic::normalize(std::span<const float> raw, size_t rows, std::span<float> out) const {
  if (norm_obs)
    obs_rms.normalize(raw, rows, out, obs_clip);
  else
    std::copy_n(raw.begin(), rows * static_cast<size_t>(obs_dim), out.begin());
}

namespace {
// Rows [0, rows) in fixed chunks: `chunk_fn(c, r0, n)` fills the logits (and values) of chunk c's
// rows; with a comm of R > 1 ranks each rank computes its block of chunks and the rows are
// gathered.
template <class ChunkFn>
void forward_chunks(const ActorCritic& ac, int rows, int chunk_rows, Executor& exec,
                    ForwardWork& work, std::span<float> logits, std::span<float> values,
                    bool want_values, Comm* comm, ChunkFn chunk_fn) {
  const int chunks = (rows + chunk_rows - 1) / chunk_rows;
  const bool split = comm && comm->size() > 1;
  const int c0 = split ? comm->first(comm->rank(), chunks) : 0;
  const int c1 = split ? comm->first(comm->rank() + 1, chunks) : chunks;
  if (static_cast<int>(work.actor.size()) < chunks) {
    work.actor.resize(static_cast<size_t>(chunks));
    work.critic.resize(static_cast<size_t>(chunks));
  }
  exec.parallel_for(c1 - c0, 1, [&](int cb, int ce) {
    for (int c = c0 + cb; c < c0 + ce; ++c) {
      const int r0 = c * chunk_rows;
      chunk_fn(c, r0, std::min(chunk_rows, rows - r0));
    }
  });
  if (!split) return;
  // Every rank's rows to every rank, in place: rank r's rows are [first chunk row, last).
  const int a = ac.num_actions, nv = ac.value_heads;
  Comm::Kind kind(*comm, "inference");
  std::vector<size_t> rows_of(static_cast<size_t>(comm->size()));
  for (int r = 0; r < comm->size(); ++r) {
    const int lo = std::min(rows, comm->first(r, chunks) * chunk_rows);
    const int hi = std::min(rows, comm->first(r + 1, chunks) * chunk_rows);
    rows_of[static_cast<size_t>(r)] = static_cast<size_t>(hi - lo);
  }
  const size_t lo = static_cast<size_t>(std::min(rows, c0 * chunk_rows));
  const size_t mine = rows_of[static_cast<size_t>(comm->rank())];
  auto gather = [&](std::span<float> out, int width) {
    std::vector<size_t> counts(rows_of.size());
    for (size_t r = 0; r < counts.size(); ++r) counts[r] = rows_of[r] * static_cast<size_t>(width);
    std::vector<float> own(
        out.begin() + static_cast<ptrdiff_t>(lo * static_cast<size_t>(width)),
        out.begin() + static_cast<ptrdiff_t>((lo + mine) * static_cast<size_t>(width)));
    comm->allgather<float>(own, out.first(static_cast<size_t>(rows) * static_cast<size_t>(width)),
                           counts);
  };
  gather(logits, a);
  if (want_values) gather(values, nv);
}
}  // namespace

void forward_batch(const ActorCritic& ac, std::span<const float> obs, int rows, int chunk_rows,
                   Executor& exec, ForwardWork& work, std::span<float> logits,
                   std::span<float> values, bool want_values, Comm* comm) {
  const int d = ac.obs_dim, a = ac.num_actions, nv = ac.value_heads;
  forward_chunks(ac, rows, chunk_rows, exec, work, logits, values, want_values, comm,
                 [&](int c, int r0, int n) {
                   ConstMatMap x(obs.data() + static_cast<size_t>(r0) * d, n, d);
                   MlpWork& wa = work.actor[static_cast<size_t>(c)];
                   ac.actor.forward(x, wa);
                   MatMap(logits.data() + static_cast<size_t>(r0) * a, n, a) = wa.h.back();
                   if (want_values) {
                     MlpWork& wc = work.critic[static_cast<size_t>(c)];
                     ac.critic.forward(x, wc, {}, &wa);  // the same x: the actor's split of it
                     MatMap(values.data() + static_cast<size_t>(r0) * nv, n, nv) = wc.h.back();
                   }
                 });
}

void forward_batch(const ActorCritic& ac, const OneHotRows& x, int chunk_rows, Executor& exec,
                   ForwardWork& work, std::span<float> logits, std::span<float> values,
                   bool want_values, Comm* comm) {
  const int a = ac.num_actions, nv = ac.value_heads;
  const Mat shared_a = ac.actor.shared_product(*x.base, x.active);
  const Mat shared_c = want_values ? ac.critic.shared_product(*x.base, x.active) : Mat();
  forward_chunks(ac, static_cast<int>(x.rows()), chunk_rows, exec, work, logits, values,
                 want_values, comm, [&](int c, int r0, int n) {
                   const size_t lo = static_cast<size_t>(r0), m = static_cast<size_t>(n);
                   const OneHotRows xc{x.base, x.group.subspan(lo, m), x.hot.subspan(lo, m),
                                       x.value.subspan(lo, m), x.active};
                   MlpWork& wa = work.actor[static_cast<size_t>(c)];
                   ac.actor.forward_one_hot(xc, shared_a, wa);
                   MatMap(logits.data() + lo * a, n, a) = wa.h.back();
                   if (want_values) {
                     MlpWork& wc = work.critic[static_cast<size_t>(c)];
                     ac.critic.forward_one_hot(xc, shared_c, wc);
                     MatMap(values.data() + lo * nv, n, nv) = wc.h.back();
                   }
                 });
}

void greedy_actions(std::span<const float> logits, int rows, int a, std::span<int32_t> out) {
  for (int i = 0; i < rows; ++i) {
    const float* l = logits.data() + static_cast<size_t>(i) * a;
    int best = 0;
    for (int k = 1; k < a; ++k)
      if (l[k] > l[best]) best = k;
    out[static_cast<size_t>(i)] = best;
  }
}

}  // namespace ige::train
