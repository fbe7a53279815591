#include "trainers/intrinsic.hpp"

#include <algorithm>
#include <cmath>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/chunked.hpp"

namespace ige::train {
namespace {

// RND's and ICM's one-hot path: a rollout's rows as columns of one base row, what a 0 normalises
// to with `rms` (its one_hot_values); `one` what each column's 1 normalises to.
struct OneHotBase {
  Mat base;
  std::vector<float> one;
  void set(const RunningMeanStd& rms, int dim) {
    std::vector<float> zero(static_cast<size_t>(dim));
    one.resize(static_cast<size_t>(dim));
    rms.one_hot_values(5.0f, zero, one);
    base = ConstMatMap(zero.data(), 1, dim);
  }
  // Each row's normalised 1 (0 for an all-zero row, whose value is unused).
  void values(std::span<const int32_t> hot, std::vector<float>& out) const {
    out.resize(hot.size());
    for (size_t k = 0; k < hot.size(); ++k)
      out[k] = hot[k] >= 0 ? one[static_cast<size_t>(hot[k])] : 0.0f;
  }
};

// chunked_grad of a network `net` whose inputs are one-hot rows of `base`: its layer 0's weights
// are the sparse block. `hot_part(acc, c)` adds chunk c's hot weight rows to acc
// (Mlp::add_hot_grad) and returns its layer-0 dz summed over its rows; after the last chunk
// base^T times their sum is added (Mlp::add_shared_grad). Chunk order: the same on any threads.
template <class Fn, class HotPart>
void one_hot_chunked_grad(Executor& exec, const Mlp& net, const Mat& base, int rows, int chunk_rows,
                          std::vector<FloatVec>& bufs, std::span<float> grad, Fn fn,
                          HotPart hot_part) {
  const std::pair<size_t, size_t> w0[1] = {{0, net.first_weight_floats()}};
  std::vector<float> dz(static_cast<size_t>(net.sizes()[1]), 0.0f);
  const int last = (rows + chunk_rows - 1) / chunk_rows - 1;
  chunked_grad(exec, rows, chunk_rows, bufs, grad, fn, nullptr, w0,
               [&](std::span<float> acc, int c) {
                 std::span<const float> part = hot_part(acc, c);
                 for (size_t k = 0; k < dz.size(); ++k) dz[k] += part[k];
                 if (c == last) net.add_shared_grad(base, dz, acc);
               });
}

class CountModule final : public IntrinsicModule {
 public:
  CountModule(double lambda, const IntrinsicConfig& c, int obs_dim, uint64_t seed)
      : IntrinsicModule(IntrinsicKind::kCount, lambda),
        simhash_(c.count_hash == "simhash"),
        bits_(c.count_bits),
        obs_dim_(obs_dim) {
    if (simhash_) {
      Pcg32 rng = Pcg32::from(seed, 0xC0047);
      projection_.resize(static_cast<size_t>(bits_) * static_cast<size_t>(obs_dim_));
      for (float& x : projection_) x = static_cast<float>(rng.normal());
    }
  }
  bool needs_obs() const override { return true; }
  bool reads_one_hot() const override { return true; }
  // Row by row in time-major, env order: the counts, and so the bonuses, do not depend on threads.
  void on_rollout(const RolloutView& r, Executor&, std::span<float> out) override {
    for (int row = 0; row < r.rows(); ++row) {
      const uint64_t key =
          r.one_hot()
              ? hot_code(r.next_hot[static_cast<size_t>(row)])
              : code(r.next_obs.data() + static_cast<size_t>(row) * static_cast<size_t>(obs_dim_));
      const uint32_t n = ++counts_[key];
      out[static_cast<size_t>(row)] = 1.0f / std::sqrt(static_cast<float>(n));
    }
  }
  void save_state(ByteWriter& w) const override {
    // Sorted, so the file does not depend on the hash map's layout.
    std::vector<std::pair<uint64_t, uint32_t>> v(counts_.begin(), counts_.end());
    std::sort(v.begin(), v.end());
    std::vector<uint64_t> keys(v.size());
    std::vector<uint32_t> n(v.size());
    for (size_t i = 0; i < v.size(); ++i) keys[i] = v[i].first, n[i] = v[i].second;
    w.put_vec(keys);
    w.put_vec(n);
  }
  void load_state(ByteReader& r) override {
    std::vector<uint64_t> keys;
    std::vector<uint32_t> n;
    r.get_vec(keys);
    r.get_vec(n);
    if (keys.size() != n.size()) r.fail("its state counts do not match its states");
    counts_.clear();
    for (size_t i = 0; i < keys.size(); ++i) counts_[keys[i]] = n[i];
  }
  uint64_t code(const float* s) const {
    if (!simhash_) {  // the observation's values (-0 read as 0)
      StateHasher h;
      for (int j = 0; j < obs_dim_; ++j) h.add(s[j] == 0.0f ? 0.0f : s[j]);
      return h.digest();
    }
    uint64_t h = 0;
    for (int k = 0; k < bits_; ++k) {
      const float* row =
          projection_.data() + static_cast<size_t>(k) * static_cast<size_t>(obs_dim_);
      double dot = 0;
      for (int j = 0; j < obs_dim_; ++j) dot += static_cast<double>(row[j]) * s[j];
      if (dot > 0) h |= 1ull << k;
    }
    return h;
  }
  // code() of the one-hot row with its 1 in column `hot` (-1: all 0), the same key as the dense
  // row's. SimHash: the projection's entry there (the dense dot product, exactly). Exact: the
  // dense row's hash, computed once per column seen (at most the states visited, each O(obs_dim)).
  uint64_t hot_code(int32_t hot) {
    if (!simhash_) {
      auto [at, fresh] = column_codes_.try_emplace(hot, 0);
      if (fresh) {
        std::vector<float> row(static_cast<size_t>(obs_dim_), 0.0f);
        if (hot >= 0) row[static_cast<size_t>(hot)] = 1.0f;
        at->second = code(row.data());
      }
      return at->second;
    }
    uint64_t h = 0;
    if (hot < 0) return h;
    for (int k = 0; k < bits_; ++k)
      if (projection_[static_cast<size_t>(k) * static_cast<size_t>(obs_dim_) +
                      static_cast<size_t>(hot)] > 0)
        h |= 1ull << k;
    return h;
  }

 private:
  bool simhash_;
  int bits_, obs_dim_;
  std::vector<float> projection_;  // SimHash projection, bits x obs_dim
  std::unordered_map<uint64_t, uint32_t> counts_;
  std::unordered_map<int32_t, uint64_t> column_codes_;  // exact: code() of each column's row
};

class IgeModule final : public IntrinsicModule {
 public:
  IgeModule(double lambda, llm::RatingService& s, int envs)
      : IntrinsicModule(IntrinsicKind::kIgeLlm, lambda),
        service_(s),
        ratings_(static_cast<size_t>(envs) * s.num_actions()),
        found_(static_cast<size_t>(envs)),
        named_(static_cast<size_t>(envs) * s.num_actions()) {}
  bool needs_keys() const override { return true; }
  void report(MetricsRow& row) const override {
    row.llm_queries = service_.counters().queries;
    row.dict_hits = service_.counters().hits;
    row.dict_size = service_.size();
  }
  // The rating of the action name whose move the agent's action index made in s_t (the index
  // itself unless the scene maps names to indices per state).
  void on_step(const StepView& v, Executor& exec, std::span<float> out) override {
    service_.lookup(v.env, v.keys, exec, ratings_, found_);
    const size_t a = static_cast<size_t>(service_.num_actions());
    const NamedActions* per_state = v.env.capability<NamedActions>();
    if (per_state) per_state->named_actions(named_);
    for (size_t i = 0; i < out.size(); ++i) {
      out[i] = 0.0f;
      if (!found_[i]) continue;
      if (!per_state) {
        out[i] = ratings_[i * a + static_cast<size_t>(v.actions[i])];
        continue;
      }
      for (size_t j = 0; j < a; ++j)
        if (named_[i * a + j] == v.actions[i]) out[i] = ratings_[i * a + j];
    }
  }

 private:
  llm::RatingService& service_;
  FloatVec ratings_;
  std::vector<uint8_t> found_;
  std::vector<int32_t> named_;  // [envs x actions]: VecEnv::named_actions of s_t
};

class RndModule final : public IntrinsicModule {
 public:
  RndModule(double lambda, const IntrinsicConfig& c, int obs_dim, int envs, double gamma, int chunk,
            uint64_t seed)
      : IntrinsicModule(IntrinsicKind::kRnd, lambda),
        learning_rate_(c.intrinsic_lr),
        proportion_(c.rnd_update_proportion),
        warmup_(c.rnd_warmup_rollouts),
        gamma_(gamma),
        chunk_(chunk),
        obs_rms_(static_cast<size_t>(obs_dim)),
        ret_rms_(1),
        discounted_returns_(static_cast<size_t>(envs), 0.0) {
    target_ = Mlp({obs_dim, 64, 64, c.feature_dim});
    predictor_ = Mlp({obs_dim, 64, 64, c.feature_dim});
    Pcg32 r1 = Pcg32::from(seed, 0x7A46E7), r2 = Pcg32::from(seed, 0x94ED);
    target_.init_orthogonal(r1, std::sqrt(2.0f), std::sqrt(2.0f));
    predictor_.init_orthogonal(r2, std::sqrt(2.0f), std::sqrt(2.0f));
    adam_ = Adam(predictor_.num_params());
    grad_.assign(predictor_.num_params(), 0.0f);
  }
  bool needs_obs() const override { return true; }
  void save_state(ByteWriter& w) const override {
    ige::train::save_state(w, target_);
    ige::train::save_state(w, predictor_);
    ige::train::save_state(w, adam_);
    ige::train::save_state(w, obs_rms_);
    ige::train::save_state(w, ret_rms_);
    w.put_vec(discounted_returns_);
    w.put<int32_t>(rollouts_);
  }
  void load_state(ByteReader& r) override {
    ige::train::load_state(r, target_, "rnd target");
    ige::train::load_state(r, predictor_, "rnd predictor");
    ige::train::load_state(r, adam_, "rnd optimiser");
    ige::train::load_state(r, obs_rms_, "rnd observation normaliser");
    ige::train::load_state(r, ret_rms_, "rnd return normaliser");
    r.get_into(std::span<double>(discounted_returns_), "rnd discounted returns");
    rollouts_ = r.get<int32_t>();
  }

  bool reads_one_hot() const override { return true; }

  void on_rollout(const RolloutView& r, Executor& exec, std::span<float> out) override {
    const int rows = r.rows(), d = r.obs_dim, f = target_.out();
    one_hot_ = r.one_hot();
    if (one_hot_)
      obs_rms_.update_one_hot(r.next_hot);
    else
      obs_rms_.update(r.next_obs, static_cast<size_t>(rows));
    if (rollouts_++ < warmup_) {  // warm-up: the normaliser only
      std::fill(out.begin(), out.begin() + rows, 0.0f);
      return;
    }
    if (one_hot_) {
      // The rows as columns: each is the base row (what a 0 normalises to) but for its 1.
      base_.set(obs_rms_, d);
      hot_.assign(r.next_hot.begin(), r.next_hot.end());
      base_.values(hot_, value_);
      group_.assign(static_cast<size_t>(rows), 0);
      shared_target_ = target_.shared_product(base_.base);
      shared_predictor_ = predictor_.shared_product(base_.base);
    } else {
      inputs_.resize(static_cast<size_t>(rows) * d);
      obs_rms_.normalize(r.next_obs, static_cast<size_t>(rows), inputs_, 5.0f);
    }
    targets_.resize(static_cast<size_t>(rows) * f);
    const int chunks = (rows + chunk_ - 1) / chunk_;
    if (static_cast<int>(work_.size()) < 2 * chunks) work_.resize(static_cast<size_t>(2 * chunks));
    exec.parallel_for(chunks, 1, [&](int cb, int ce) {
      for (int c = cb; c < ce; ++c) {
        int r0 = c * chunk_, n = std::min(chunk_, rows - r0);
        MlpWork& wt = work_[static_cast<size_t>(2 * c)];
        MlpWork& wp = work_[static_cast<size_t>(2 * c + 1)];
        if (one_hot_) {
          const OneHotRows x = rows_of(r0, n);
          target_.forward_one_hot(x, shared_target_, wt);
          predictor_.forward_one_hot(x, shared_predictor_, wp);
        } else {
          ConstMatMap x(inputs_.data() + static_cast<size_t>(r0) * d, n, d);
          target_.forward(x, wt);
          predictor_.forward(x, wp, {}, &wt);
        }
        MatMap(targets_.data() + static_cast<size_t>(r0) * f, n, f) = wt.h.back();
        for (int i = 0; i < n; ++i)
          out[static_cast<size_t>(r0 + i)] =
              (wp.h.back().row(i) - wt.h.back().row(i)).squaredNorm() / static_cast<float>(f);
      }
    });
    // Discounted intrinsic returns per env, carried across episode ends (intrinsic rewards are
    // non-episodic), only to scale the bonus.
    returns_.resize(static_cast<size_t>(rows));
    for (int t = 0; t < r.steps; ++t)
      for (int i = 0; i < r.envs; ++i) {
        size_t k = static_cast<size_t>(t) * r.envs + i;
        discounted_returns_[static_cast<size_t>(i)] =
            discounted_returns_[static_cast<size_t>(i)] * gamma_ + out[k];
        returns_[k] = static_cast<float>(discounted_returns_[static_cast<size_t>(i)]);
      }
    ret_rms_.update(returns_, static_cast<size_t>(rows));
    const float inv = 1.0f / static_cast<float>(std::sqrt(ret_rms_.var()[0] + 1e-8));
    for (int k = 0; k < rows; ++k) out[static_cast<size_t>(k)] *= inv;
  }

  void update(const RolloutView& r, Executor& exec, Pcg32& rng, float) override {
    if (rollouts_ <= warmup_) return;  // a warm-up rollout: nothing was predicted
    const int rows = r.rows(), d = r.obs_dim, f = target_.out();
    constexpr int kMinibatches = 4;
    // The predictor's share of the samples, drawn row by row from the trainer's stream (in row
    // order: the same for any thread count); all of them when the proportion is 1.
    sample_order_.clear();
    for (int i = 0; i < rows; ++i)
      if (proportion_ >= 1 || rng.uniform_double() < proportion_) sample_order_.push_back(i);
    if (sample_order_.empty()) return;
    shuffle_indices(sample_order_, rng);
    if (one_hot_) shared_predictor_ = predictor_.shared_product(base_.base);
    const int kept = static_cast<int>(sample_order_.size());
    const int mb = std::max(1, kept / kMinibatches);
    for (int m0 = 0; m0 + mb <= kept; m0 += mb) {
      const float scale = 2.0f / static_cast<float>(f * mb);
      size_t chunks = static_cast<size_t>((mb + chunk_ - 1) / chunk_);
      if (cwork_.size() < chunks) cwork_.resize(chunks);
      auto chunk = [&](int c, int b0, int n, std::span<float> g) {
        ChunkWork& cw = cwork_[static_cast<size_t>(c)];
        cw.t.resize(n, f);
        if (one_hot_) {
          cw.hot.resize(static_cast<size_t>(n)), cw.value.resize(static_cast<size_t>(n));
        } else {
          cw.x.resize(n, d);
        }
        for (int i = 0; i < n; ++i) {
          const int row = sample_order_[static_cast<size_t>(m0 + b0 + i)];
          if (one_hot_) {
            cw.hot[static_cast<size_t>(i)] = hot_[static_cast<size_t>(row)];
            cw.value[static_cast<size_t>(i)] = value_[static_cast<size_t>(row)];
          } else {
            cw.x.row(i) = ConstMatMap(inputs_.data() + static_cast<size_t>(row) * d, 1, d);
          }
          cw.t.row(i) = ConstMatMap(targets_.data() + static_cast<size_t>(row) * f, 1, f);
        }
        if (one_hot_) {
          const OneHotRows x{&base_.base, std::span<const int32_t>(group_.data(), cw.hot.size()),
                             cw.hot, cw.value};
          predictor_.forward_one_hot(x, shared_predictor_, cw.w);
          cw.dout = (cw.w.h.back() - cw.t) * scale;
          cw.group_dz.assign(static_cast<size_t>(predictor_.sizes()[1]), 0.0f);
          predictor_.backward_one_hot(x, cw.w, cw.dout, g, cw.group_dz);
        } else {
          predictor_.forward(cw.x, cw.w);
          cw.dout = (cw.w.h.back() - cw.t) * scale;
          predictor_.backward(cw.x, cw.w, cw.dout, g);
        }
      };
      if (one_hot_) {
        one_hot_chunked_grad(exec, predictor_, base_.base, mb, chunk_, bufs_, grad_, chunk,
                             [&](std::span<float> acc, int c) {
                               const ChunkWork& cw = cwork_[static_cast<size_t>(c)];
                               predictor_.add_hot_grad(cw.hot, cw.w, acc);
                               return std::span<const float>(cw.group_dz);
                             });
      } else {
        chunked_grad(exec, mb, chunk_, bufs_, grad_, chunk);
      }
      adam_.step(predictor_.params(), grad_, static_cast<float>(learning_rate_));
      if (one_hot_) shared_predictor_ = predictor_.shared_product(base_.base);
    }
  }

 private:
  struct ChunkWork {
    Mat x, t, dout;
    MlpWork w;
    std::vector<int32_t> hot;  // the one-hot path: the chunk's rows as columns
    std::vector<float> value, group_dz;
  };
  // Rows [r0, r0 + n) of the last on_rollout's one-hot rows.
  OneHotRows rows_of(int r0, int n) const {
    const size_t b = static_cast<size_t>(r0), m = static_cast<size_t>(n);
    return OneHotRows{&base_.base, std::span<const int32_t>(group_.data() + b, m),
                      std::span<const int32_t>(hot_.data() + b, m),
                      std::span<const float>(value_.data() + b, m)};
  }
  Mlp target_, predictor_;
  Adam adam_;
  double learning_rate_, proportion_;
  int warmup_;
  int rollouts_ = 0;  // rollouts seen by on_rollout
  double gamma_;
  int chunk_;
  RunningMeanStd obs_rms_, ret_rms_;
  std::vector<double> discounted_returns_;
  FloatVec inputs_, targets_, returns_, grad_;
  std::vector<MlpWork> work_;
  std::vector<FloatVec> bufs_;
  std::vector<ChunkWork> cwork_;
  std::vector<int> sample_order_;
  // The one-hot path (the last rollout came as columns): the normalised base row, each row's
  // column and normalised 1, and the networks' products of the base row.
  bool one_hot_ = false;
  OneHotBase base_;
  Mat shared_target_, shared_predictor_;
  std::vector<int32_t> hot_, group_;
  std::vector<float> value_;
};

class IcmModule final : public IntrinsicModule {
 public:
  IcmModule(double lambda, const IntrinsicConfig& c, int obs_dim, int na, int chunk, uint64_t seed)
      : IntrinsicModule(IntrinsicKind::kIcm, lambda),
        beta_(c.icm_beta),
        learning_rate_(c.intrinsic_lr),
        chunk_(chunk),
        num_actions_(na),
        feature_dim_(c.feature_dim),
        obs_rms_(static_cast<size_t>(obs_dim)) {
    features_ = Mlp({obs_dim, 64, feature_dim_});
    inverse_model_ = Mlp({2 * feature_dim_, 64, na});
    forward_model_ = Mlp({feature_dim_ + na, 64, feature_dim_});
    Pcg32 r1 = Pcg32::from(seed, 0xFEA7), r2 = Pcg32::from(seed, 0x1A7),
          r3 = Pcg32::from(seed, 0xF3D);
    features_.init_orthogonal(r1, std::sqrt(2.0f), 1.0f);
    inverse_model_.init_orthogonal(r2, std::sqrt(2.0f), 0.01f);
    forward_model_.init_orthogonal(r3, std::sqrt(2.0f), 1.0f);
    num_params_ =
        features_.num_params() + inverse_model_.num_params() + forward_model_.num_params();
    adam_ = Adam(num_params_);
    grad_.assign(num_params_, 0.0f);
    params_.assign(num_params_, 0.0f);
  }
  bool needs_obs() const override { return true; }
  void save_state(ByteWriter& w) const override {
    ige::train::save_state(w, features_);
    ige::train::save_state(w, inverse_model_);
    ige::train::save_state(w, forward_model_);
    ige::train::save_state(w, adam_);
    ige::train::save_state(w, obs_rms_);
  }
  void load_state(ByteReader& r) override {
    ige::train::load_state(r, features_, "icm features");
    ige::train::load_state(r, inverse_model_, "icm inverse model");
    ige::train::load_state(r, forward_model_, "icm forward model");
    ige::train::load_state(r, adam_, "icm optimiser");
    ige::train::load_state(r, obs_rms_, "icm observation normaliser");
  }

  bool reads_one_hot() const override { return true; }

  void on_rollout(const RolloutView& r, Executor& exec, std::span<float> out) override {
    const int rows = r.rows(), d = r.obs_dim;
    one_hot_ = r.one_hot();
    if (one_hot_) {
      // s_t and s_{t+1} as columns of one base row (both normalised with s_t's statistics).
      obs_rms_.update_one_hot(r.hot);
      base_.set(obs_rms_, d);
      hot_.assign(r.hot.begin(), r.hot.end());
      next_hot_.assign(r.next_hot.begin(), r.next_hot.end());
      base_.values(hot_, value_);
      base_.values(next_hot_, next_value_);
      group_.assign(static_cast<size_t>(rows), 0);
      shared_features_ = features_.shared_product(base_.base);
    } else {
      obs_rms_.update(r.obs, static_cast<size_t>(rows));
      obs_normed_.resize(static_cast<size_t>(rows) * d),
          next_normed_.resize(static_cast<size_t>(rows) * d);
      obs_rms_.normalize(r.obs, static_cast<size_t>(rows), obs_normed_, 5.0f);
      obs_rms_.normalize(r.next_obs, static_cast<size_t>(rows), next_normed_, 5.0f);
    }
    const int chunks = (rows + chunk_ - 1) / chunk_;
    if (cwork_.size() < static_cast<size_t>(chunks)) cwork_.resize(static_cast<size_t>(chunks));
    exec.parallel_for(chunks, 1, [&](int cb, int ce) {
      for (int c = cb; c < ce; ++c) {
        int r0 = c * chunk_, n = std::min(chunk_, rows - r0);
        ChunkWork& w = cwork_[static_cast<size_t>(c)];
        forward(
            r, r0, n, [&](int i) { return r0 + i; }, w);
        for (int i = 0; i < n; ++i)
          out[static_cast<size_t>(r0 + i)] =
              0.5f * (w.wfw.h.back().row(i) - w.wf2.h.back().row(i)).squaredNorm();
      }
    });
  }

  void update(const RolloutView& r, Executor& exec, Pcg32& rng, float) override {
    const int rows = r.rows();
    constexpr int kMinibatches = 4;
    sample_order_.resize(static_cast<size_t>(rows));
    for (int i = 0; i < rows; ++i) sample_order_[static_cast<size_t>(i)] = i;
    shuffle_indices(sample_order_, rng);
    const int mb = std::max(1, rows / kMinibatches);
    const size_t nf = features_.num_params(), ni = inverse_model_.num_params();
    if (one_hot_) shared_features_ = features_.shared_product(base_.base);
    for (int m0 = 0; m0 + mb <= rows; m0 += mb) {
      size_t chunks = static_cast<size_t>((mb + chunk_ - 1) / chunk_);
      if (cwork_.size() < chunks) cwork_.resize(chunks);
      auto chunk = [&](int c, int b0, int n, std::span<float> g) {
        ChunkWork& w = cwork_[static_cast<size_t>(c)];
        forward(
            r, b0, n, [&](int i) { return sample_order_[static_cast<size_t>(m0 + b0 + i)]; }, w);
        const float inv_m = 1.0f / static_cast<float>(mb);
        // Inverse model: softmax cross-entropy on a_t.
        Mat& lg = w.wi.h.back();
        Mat dl(n, num_actions_);
        for (int i = 0; i < n; ++i) {
          float mx = lg.row(i).maxCoeff();
          Eigen::RowVectorXf p = (lg.row(i).array() - mx).exp().matrix();
          p /= p.sum();
          p(w.act[static_cast<size_t>(i)]) -= 1.0f;
          dl.row(i) = p * ((1.0f - static_cast<float>(beta_)) * inv_m);
        }
        std::span<float> gf = g.subspan(0, nf), gi = g.subspan(nf, ni), gw = g.subspan(nf + ni);
        inverse_model_.backward(w.inv_in, w.wi, dl, gi, true);
        Mat df1 = w.wi.dx.leftCols(feature_dim_), df2 = w.wi.dx.rightCols(feature_dim_);
        // Forward model: squared error against phi(s') held fixed.
        Mat dp = (w.wfw.h.back() - w.wf2.h.back()) * (static_cast<float>(beta_) * inv_m);
        forward_model_.backward(w.fwd_in, w.wfw, dp, gw, true);
        df1 += w.wfw.dx.leftCols(feature_dim_);
        if (one_hot_) {
          w.group_dz.assign(static_cast<size_t>(features_.sizes()[1]), 0.0f);
          features_.backward_one_hot(w.rows1(base_.base, group_), w.wf1, df1, gf, w.group_dz);
          features_.backward_one_hot(w.rows2(base_.base, group_), w.wf2, df2, gf, w.group_dz);
        } else {
          features_.backward(w.x1, w.wf1, df1, gf);
          features_.backward(w.x2, w.wf2, df2, gf);
        }
      };
      if (one_hot_) {
        one_hot_chunked_grad(exec, features_, base_.base, mb, chunk_, bufs_, grad_, chunk,
                             [&](std::span<float> acc, int c) {
                               const ChunkWork& w = cwork_[static_cast<size_t>(c)];
                               features_.add_hot_grad(w.hot1, w.wf1, acc);
                               features_.add_hot_grad(w.hot2, w.wf2, acc);
                               return std::span<const float>(w.group_dz);
                             });
      } else {
        chunked_grad(exec, mb, chunk_, bufs_, grad_, chunk);
      }
      // One Adam over the three networks' parameters, laid end to end.
      pack();
      adam_.step(params_, grad_, static_cast<float>(learning_rate_));
      unpack();
      if (one_hot_) shared_features_ = features_.shared_product(base_.base);
    }
  }

 private:
  struct ChunkWork {
    Mat x1, x2, inv_in, fwd_in;
    MlpWork wf1, wf2, wi, wfw;
    std::vector<int32_t> act;
    // The one-hot path: s_t's and s_{t+1}'s columns and normalised 1s, layer 0's summed dz.
    std::vector<int32_t> hot1, hot2;
    std::vector<float> value1, value2, group_dz;
    OneHotRows rows1(const Mat& base, const std::vector<int32_t>& group) const {
      return {&base, std::span<const int32_t>(group.data(), hot1.size()), hot1, value1};
    }
    OneHotRows rows2(const Mat& base, const std::vector<int32_t>& group) const {
      return {&base, std::span<const int32_t>(group.data(), hot2.size()), hot2, value2};
    }
  };
  template <class RowOf>
  void forward(const RolloutView& r, int, int n, RowOf row_of, ChunkWork& w) {
    const int d = r.obs_dim;
    w.act.resize(static_cast<size_t>(n));
    if (one_hot_) {
      w.hot1.resize(static_cast<size_t>(n)), w.hot2.resize(static_cast<size_t>(n));
      w.value1.resize(static_cast<size_t>(n)), w.value2.resize(static_cast<size_t>(n));
    } else {
      w.x1.resize(n, d), w.x2.resize(n, d);
    }
    for (int i = 0; i < n; ++i) {
      const int row = row_of(i);
      const size_t k = static_cast<size_t>(row), u = static_cast<size_t>(i);
      if (one_hot_) {
        w.hot1[u] = hot_[k], w.hot2[u] = next_hot_[k];
        w.value1[u] = value_[k], w.value2[u] = next_value_[k];
      } else {
        w.x1.row(i) = ConstMatMap(obs_normed_.data() + k * d, 1, d);
        w.x2.row(i) = ConstMatMap(next_normed_.data() + k * d, 1, d);
      }
      w.act[u] = r.actions[k];
    }
    if (one_hot_) {
      features_.forward_one_hot(w.rows1(base_.base, group_), shared_features_, w.wf1);
      features_.forward_one_hot(w.rows2(base_.base, group_), shared_features_, w.wf2);
    } else {
      features_.forward(w.x1, w.wf1);
      features_.forward(w.x2, w.wf2);
    }
    w.inv_in.resize(n, 2 * feature_dim_);
    w.inv_in << w.wf1.h.back(), w.wf2.h.back();
    inverse_model_.forward(w.inv_in, w.wi);
    w.fwd_in.setZero(n, feature_dim_ + num_actions_);
    w.fwd_in.leftCols(feature_dim_) = w.wf1.h.back();
    for (int i = 0; i < n; ++i) w.fwd_in(i, feature_dim_ + w.act[static_cast<size_t>(i)]) = 1.0f;
    forward_model_.forward(w.fwd_in, w.wfw);
  }
  void pack() {
    auto a = features_.params(), b = inverse_model_.params(), c = forward_model_.params();
    std::copy(a.begin(), a.end(), params_.begin());
    std::copy(b.begin(), b.end(), params_.begin() + static_cast<ptrdiff_t>(a.size()));
    std::copy(c.begin(), c.end(), params_.begin() + static_cast<ptrdiff_t>(a.size() + b.size()));
  }
  void unpack() {
    auto a = features_.params(), b = inverse_model_.params(), c = forward_model_.params();
    std::copy_n(params_.begin(), a.size(), a.begin());
    std::copy_n(params_.begin() + static_cast<ptrdiff_t>(a.size()), b.size(), b.begin());
    std::copy_n(params_.begin() + static_cast<ptrdiff_t>(a.size() + b.size()), c.size(), c.begin());
  }

  double beta_, learning_rate_;
  int chunk_, num_actions_, feature_dim_;
  Mlp features_, inverse_model_, forward_model_;
  size_t num_params_ = 0;
  Adam adam_;
  RunningMeanStd obs_rms_;
  FloatVec grad_, params_, obs_normed_, next_normed_;
  std::vector<FloatVec> bufs_;
  std::vector<ChunkWork> cwork_;
  std::vector<int> sample_order_;
  // The one-hot path (the last rollout came as columns), as RND's.
  bool one_hot_ = false;
  OneHotBase base_;
  Mat shared_features_;
  std::vector<int32_t> hot_, next_hot_, group_;
  std::vector<float> value_, next_value_;
};

}  // namespace

const char* intrinsic_name(IntrinsicKind kind) {
  switch (kind) {
    case IntrinsicKind::kIgeLlm:
      return "ige";
    case IntrinsicKind::kCount:
      return "count";
    case IntrinsicKind::kIcm:
      return "icm";
    case IntrinsicKind::kRnd:
      return "rnd";
  }
  return "?";
}

std::unique_ptr<IntrinsicModule> make_count(double lambda, const IntrinsicConfig& c, int obs_dim,
                                            uint64_t seed) {
  return std::make_unique<CountModule>(lambda, c, obs_dim, seed);
}
std::unique_ptr<IntrinsicModule> make_icm(double lambda, const IntrinsicConfig& c, int obs_dim,
                                          int na, int chunk, uint64_t seed) {
  return std::make_unique<IcmModule>(lambda, c, obs_dim, na, chunk, seed);
}
std::unique_ptr<IntrinsicModule> make_rnd(double lambda, const IntrinsicConfig& c, int obs_dim,
                                          int envs, double gamma, int chunk, uint64_t seed) {
  return std::make_unique<RndModule>(lambda, c, obs_dim, envs, gamma, chunk, seed);
}
std::unique_ptr<IntrinsicModule> make_ige(double lambda, llm::RatingService& s, int envs) {
  return std::make_unique<IgeModule>(lambda, s, envs);
}

std::vector<std::unique_ptr<IntrinsicModule>> make_modules(const TrainConfig& c, int obs_dim,
                                                           int na, llm::RatingService* ratings) {
  std::vector<std::unique_ptr<IntrinsicModule>> m;
  const std::string& name = c.intrinsic.method;
  const IntrinsicConfig& ic = c.intrinsic;
  if (method_uses_llm(name)) {
    IGE_ASSERT(ratings != nullptr, "IGE methods need a rating service");
    m.push_back(make_ige(ic.lambda_ige, *ratings, c.ppo.num_envs));
  }
  auto has = [&](const std::string& part) { return name == part || name == "ige+" + part; };
  if (has("count")) m.push_back(make_count(ic.lambda_count, ic, obs_dim, c.seed ^ 0x3C0));
  if (has("icm"))
    m.push_back(make_icm(ic.lambda_icm, ic, obs_dim, na, c.ppo.chunk_rows, c.seed ^ 0x1C3));
  if (has("rnd"))
    m.push_back(make_rnd(ic.lambda_rnd, ic, obs_dim, c.ppo.num_envs,
                         c.ppo.intrinsic_head ? c.ppo.gamma_intrinsic : c.ppo.gamma,
                         c.ppo.chunk_rows, c.seed ^ 0x2ED));
  if (ic.decay == "all")
    for (auto& module : m) module->set_decays(true);
  return m;
}

}  // namespace ige::train
