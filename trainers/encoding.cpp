#include "trainers/encoding.hpp"

#include <algorithm>

#include "engine/error.hpp"

namespace ige::train {
namespace {

/// How many parameters the actor and the critic have (the gradient holds [actor | critic]).
struct NetSizes {
  size_t actor = 0, critic = 0;
  explicit NetSizes(const ActorCritic& ac)
      : actor(ac.actor.num_params()), critic(ac.critic.num_params()) {}
};

class DenseEncoding final : public ObservationEncoding {
 public:
  DenseEncoding(const ActorCritic& ac, int steps, int envs, int chunk_rows, Executor& exec)
      : num_envs_(envs), obs_dim_(ac.obs_dim), chunk_rows_(chunk_rows), exec_(exec) {
    const size_t nd = static_cast<size_t>(envs) * static_cast<size_t>(obs_dim_);
    rows_.resize(static_cast<size_t>(steps) * nd);
    next_.resize(nd);
    const NetSizes p(ac);
    active_.actor = {{0, p.actor}};
    active_.critic = {{0, p.critic}};
    active_.gradient = {{0, p.actor + p.critic}};
  }

  void forward_step(const VecEnv& env, int step, ActorCritic& ac, ForwardWork& work,
                    std::span<float> logits, std::span<float> values, Comm* comm) override {
    const size_t n = static_cast<size_t>(num_envs_), nd = n * static_cast<size_t>(obs_dim_);
    auto raw = env.observations();
    if (ac.norm_obs) ac.obs_rms.update(raw, n);
    const std::span<float> normed(rows_.data() + static_cast<size_t>(step) * nd, nd);
    ac.normalize(raw, n, normed);
    forward_batch(ac, normed, num_envs_, chunk_rows_, exec_, work, logits, values, true, comm);
  }

  void forward_next(const VecEnv& env, const ActorCritic& ac, ForwardWork& work,
                    std::span<float> logits, std::span<float> values, Comm* comm) override {
    ac.normalize(env.observations(), static_cast<size_t>(num_envs_), next_);
    forward_batch(ac, next_, num_envs_, chunk_rows_, exec_, work, logits, values, true, comm);
  }

  size_t gradient_scratch() const override { return 0; }

  void begin_minibatch(const ActorCritic&, size_t chunks) override {
    if (inputs_.size() < chunks) inputs_.resize(chunks);
  }

  void forward_rows(const ActorCritic& ac, int chunk, std::span<const int> rows, MlpWork& actor,
                    MlpWork& critic) override {
    Input& in = inputs_[static_cast<size_t>(chunk)];
    const Eigen::Index n = static_cast<Eigen::Index>(rows.size());
    in.step.resize(rows.size());
    in.x.resize(n, obs_dim_);
    for (Eigen::Index i = 0; i < n; ++i) {
      const size_t k = static_cast<size_t>(rows[static_cast<size_t>(i)]);
      // row k was normalised at step k / num_envs (the statistics move every step)
      in.step[static_cast<size_t>(i)] = static_cast<int32_t>(k / static_cast<size_t>(num_envs_));
      in.x.row(i) = ConstMatMap(rows_.data() + k * static_cast<size_t>(obs_dim_), 1, obs_dim_);
    }
    ac.actor.forward(in.x, actor, in.step);
    ac.critic.forward(in.x, critic, in.step, &actor);
  }

  void backward_rows(const ActorCritic& ac, int chunk, MlpWork& actor, MlpWork& critic,
                     const Mat& dlogits, const Mat& dvalues, std::span<float> grad) const override {
    const Input& in = inputs_[static_cast<size_t>(chunk)];
    const NetSizes p(ac);
    ac.actor.backward(in.x, actor, dlogits, grad.subspan(0, p.actor));
    ac.critic.backward(in.x, critic, dvalues, grad.subspan(p.actor, p.critic));
  }

  std::span<const std::pair<size_t, size_t>> sparse_blocks() const override { return {}; }
  void add_sparse(const ActorCritic&, int, const MlpWork&, const MlpWork&,
                  std::span<float>) const override {}
  void finish_gradient(const ActorCritic&, std::span<float>) const override {}
  const ActiveParams& active_params() const override { return active_; }

 private:
  struct Input {
    Mat x;
    std::vector<int32_t> step;  ///< each row's rollout step (its normaliser statistics)
  };
  int num_envs_, obs_dim_, chunk_rows_;
  Executor& exec_;
  FloatVec rows_;  ///< [steps x envs x obs_dim] the rows as normalised at their step
  FloatVec next_;  ///< s_T normalised
  std::vector<Input> inputs_;
  ActiveParams active_;
};

/// One-hot rows kept compact: row k of the rollout is base_ row k / envs (what a 0 normalised to
/// at that step) with column columns_[k] holding values_[k] (what its 1 normalised to). The
/// update's gradient scratch holds each network's layer-0 dz summed per rollout step
/// (Mlp::backward_one_hot), which finish_gradient turns into W0's gradient.
class OneHotEncoding final : public ObservationEncoding {
 public:
  OneHotEncoding(const ActorCritic& ac, int steps, int envs, int chunk_rows, Executor& exec)
      : steps_(steps), num_envs_(envs), obs_dim_(ac.obs_dim), chunk_rows_(chunk_rows), exec_(exec) {
    const size_t rows = static_cast<size_t>(steps) * static_cast<size_t>(envs);
    const size_t n = static_cast<size_t>(envs);
    base_.resize(steps, obs_dim_);
    step_base_.resize(1, obs_dim_);
    columns_.resize(rows), values_.resize(rows);
    one_group_.assign(n, 0);
    seen_.assign(static_cast<size_t>(obs_dim_), 0);
    next_columns_.resize(n), next_values_.resize(n);
    one_values_.resize(static_cast<size_t>(obs_dim_));
    const NetSizes p(ac);
    actor_dz_at_ = p.actor + p.critic;
    critic_dz_at_ = actor_dz_at_ + actor_dz_floats(ac);
    scratch_floats_ = actor_dz_floats(ac) + critic_dz_floats(ac);
    sparse_[0] = {0, ac.actor.first_weight_floats()};
    sparse_[1] = {p.actor, p.actor + ac.critic.first_weight_floats()};
    rebuild_ranges(ac);  // no column yet: Adam and the norm still take every other parameter
  }

  void forward_step(const VecEnv& env, int step, ActorCritic& ac, ForwardWork& work,
                    std::span<float> logits, std::span<float> values, Comm* comm) override {
    const size_t row0 = static_cast<size_t>(step) * static_cast<size_t>(num_envs_);
    const std::span<int32_t> cols(columns_.data() + row0, static_cast<size_t>(num_envs_));
    const std::span<float> vals(values_.data() + row0, static_cast<size_t>(num_envs_));
    rows_now(env, ac, &ac.obs_rms, cols, vals);
    mark_active(ac, cols);
    base_.row(step) = step_base_.row(0);
    forward_batch(ac, OneHotRows{&step_base_, one_group_, cols, vals, &active_columns_},
                  chunk_rows_, exec_, work, logits, values, true, comm);
  }

  void forward_next(const VecEnv& env, const ActorCritic& ac, ForwardWork& work,
                    std::span<float> logits, std::span<float> values, Comm* comm) override {
    rows_now(env, ac, nullptr, next_columns_, next_values_);
    forward_batch(
        ac, OneHotRows{&step_base_, one_group_, next_columns_, next_values_, &active_columns_},
        chunk_rows_, exec_, work, logits, values, true, comm);
  }

  size_t gradient_scratch() const override { return scratch_floats_; }

  void begin_minibatch(const ActorCritic& ac, size_t chunks) override {
    if (inputs_.size() < chunks) inputs_.resize(chunks);
    // What each rollout step's base row gives layer 0, once per minibatch.
    shared_actor_ = ac.actor.shared_product(base_, &active_columns_);
    shared_critic_ = ac.critic.shared_product(base_, &active_columns_);
  }

  void forward_rows(const ActorCritic& ac, int chunk, std::span<const int> rows, MlpWork& actor,
                    MlpWork& critic) override {
    Input& in = inputs_[static_cast<size_t>(chunk)];
    in.step.resize(rows.size()), in.column.resize(rows.size()), in.value.resize(rows.size());
    for (size_t u = 0; u < rows.size(); ++u) {
      const size_t k = static_cast<size_t>(rows[u]);
      in.step[u] = static_cast<int32_t>(k / static_cast<size_t>(num_envs_));
      in.column[u] = columns_[k];
      in.value[u] = values_[k];
    }
    ac.actor.forward_one_hot(rows_of(in), shared_actor_, actor);
    ac.critic.forward_one_hot(rows_of(in), shared_critic_, critic);
  }

  void backward_rows(const ActorCritic& ac, int chunk, MlpWork& actor, MlpWork& critic,
                     const Mat& dlogits, const Mat& dvalues, std::span<float> grad) const override {
    const Input& in = inputs_[static_cast<size_t>(chunk)];
    const NetSizes p(ac);
    ac.actor.backward_one_hot(rows_of(in), actor, dlogits, grad.subspan(0, p.actor),
                              grad.subspan(actor_dz_at_, actor_dz_floats(ac)));
    ac.critic.backward_one_hot(rows_of(in), critic, dvalues, grad.subspan(p.actor, p.critic),
                               grad.subspan(critic_dz_at_, critic_dz_floats(ac)));
  }

  std::span<const std::pair<size_t, size_t>> sparse_blocks() const override { return sparse_; }

  void add_sparse(const ActorCritic& ac, int chunk, const MlpWork& actor, const MlpWork& critic,
                  std::span<float> acc) const override {
    const Input& in = inputs_[static_cast<size_t>(chunk)];
    const NetSizes p(ac);
    ac.actor.add_hot_grad(in.column, actor, acc.subspan(0, p.actor));
    ac.critic.add_hot_grad(in.column, critic, acc.subspan(p.actor, p.critic));
  }

  void finish_gradient(const ActorCritic& ac, std::span<float> grad) const override {
    const NetSizes p(ac);
    const std::span<float> params_grad = grad.first(p.actor + p.critic);
    const std::span<const float> scratch(grad);
    ac.actor.add_shared_grad(base_, scratch.subspan(actor_dz_at_, actor_dz_floats(ac)),
                             params_grad.first(p.actor), &active_columns_);
    ac.critic.add_shared_grad(base_, scratch.subspan(critic_dz_at_, critic_dz_floats(ac)),
                              params_grad.subspan(p.actor), &active_columns_);
  }

  const ActiveParams& active_params() const override { return active_; }

  void restored(const ActorCritic& ac, const Adam& actor_adam, const Adam& critic_adam) override {
    // The columns seen so far: those the normaliser has a mean for, and any whose weight rows
    // Adam has moved (a superset is exact: Adam leaves zero rows as they are).
    active_columns_.clear();
    std::fill(seen_.begin(), seen_.end(), 0);
    std::vector<int32_t> cols;
    auto moved = [&](const Mlp& net, const Adam& a, int j) {
      const size_t h = static_cast<size_t>(net.sizes()[1]), lo = static_cast<size_t>(j) * h;
      for (size_t k = lo; k < lo + h; ++k)
        if (a.m()[k] != 0.0f || a.v()[k] != 0.0f) return true;
      return false;
    };
    for (int j = 0; j < obs_dim_; ++j)
      if (ac.obs_rms.mean()[static_cast<size_t>(j)] != 0.0 || moved(ac.actor, actor_adam, j) ||
          moved(ac.critic, critic_adam, j))
        cols.push_back(j);
    mark_active(ac, cols);
  }

 private:
  struct Input {
    std::vector<int32_t> step;    ///< each row's rollout step: its base row
    std::vector<int32_t> column;  ///< each row's hot column
    FloatVec value;               ///< what each row's 1 normalised to
  };
  OneHotRows rows_of(const Input& in) const {
    return OneHotRows{&base_, in.step, in.column, in.value, &active_columns_};
  }
  size_t actor_dz_floats(const ActorCritic& ac) const {
    return static_cast<size_t>(steps_) * static_cast<size_t>(ac.actor.sizes()[1]);
  }
  size_t critic_dz_floats(const ActorCritic& ac) const {
    return static_cast<size_t>(steps_) * static_cast<size_t>(ac.critic.sizes()[1]);
  }

  /// The env's one-hot rows now into cols / vals (what they normalise to with the current
  /// statistics), step_base_ their base row; `stats`, if not null, first gets them added.
  void rows_now(const VecEnv& env, const ActorCritic& ac, RunningMeanStd* stats,
                std::span<int32_t> cols, std::span<float> vals) {
    require<OneHotObservations>(env, "the one-hot rows").one_hot_columns(cols);
    const std::span<float> zero(step_base_.row(0).data(), static_cast<size_t>(obs_dim_));
    if (ac.norm_obs) {
      if (stats) stats->update_one_hot(cols);
      ac.obs_rms.one_hot_values(ac.obs_clip, zero, one_values_);
    } else {
      std::fill(zero.begin(), zero.end(), 0.0f);
      std::fill(one_values_.begin(), one_values_.end(), 1.0f);
    }
    for (size_t i = 0; i < cols.size(); ++i)
      vals[i] = cols[i] >= 0 ? one_values_[static_cast<size_t>(cols[i])] : 0.0f;
  }

  /// Adds the columns not seen before to active_columns_ (kept sorted).
  void mark_active(const ActorCritic& ac, std::span<const int32_t> cols) {
    bool added = false;
    for (int32_t c : cols)
      if (c >= 0 && !seen_[static_cast<size_t>(c)]) {
        seen_[static_cast<size_t>(c)] = 1;
        active_columns_.push_back(c);
        added = true;
      }
    if (!added) return;
    std::sort(active_columns_.begin(), active_columns_.end());
    rebuild_ranges(ac);
  }

  void rebuild_ranges(const ActorCritic& ac) {
    auto of = [&](const Mlp& net, IndexRanges& out) {
      const size_t h = static_cast<size_t>(net.sizes()[1]);
      out.clear();
      for (int32_t c : active_columns_) {
        const size_t lo = static_cast<size_t>(c) * h;
        if (!out.empty() && out.back().second == lo)
          out.back().second = lo + h;
        else
          out.emplace_back(lo, lo + h);
      }
      out.emplace_back(net.first_weight_floats(), net.num_params());
    };
    of(ac.actor, active_.actor);
    of(ac.critic, active_.critic);
    active_.gradient = active_.actor;
    const size_t na = ac.actor.num_params();
    for (const auto& [lo, hi] : active_.critic) active_.gradient.emplace_back(na + lo, na + hi);
  }

  int steps_, num_envs_, obs_dim_, chunk_rows_;
  Executor& exec_;
  Mat base_;                        ///< [steps x obs_dim] what a 0 normalised to at each step
  Mat step_base_;                   ///< [1 x obs_dim] the same now
  std::vector<int32_t> columns_;    ///< [rows] each row's hot column (-1: an all-zero row)
  FloatVec values_;                 ///< [rows] what each row's 1 normalised to
  std::vector<int32_t> one_group_;  ///< [envs] all 0: a step's rows share one base row
  std::vector<int32_t> next_columns_;
  FloatVec next_values_, one_values_;
  // The columns any rollout held (sorted): elsewhere the base rows are exactly 0, and so are
  // layer 0's weight rows' gradients and Adam moments, so the base products, Adam and the
  // gradient norm leave them out (Adam and the norm: the same bits as over every row; the
  // products: the same sums less exact zeros).
  std::vector<uint8_t> seen_;
  std::vector<int32_t> active_columns_;
  ActiveParams active_;
  size_t actor_dz_at_ = 0, critic_dz_at_ = 0;  ///< the scratch's offsets in the gradient
  size_t scratch_floats_ = 0;
  std::pair<size_t, size_t> sparse_[2];
  Mat shared_actor_, shared_critic_;
  std::vector<Input> inputs_;
};

}  // namespace

std::unique_ptr<ObservationEncoding> make_dense_encoding(const ActorCritic& ac, int steps,
                                                         int num_envs, int chunk_rows,
                                                         Executor& exec) {
  return std::make_unique<DenseEncoding>(ac, steps, num_envs, chunk_rows, exec);
}

std::unique_ptr<ObservationEncoding> make_encoding(const VecEnv& env, const ActorCritic& ac,
                                                   const PpoConfig& ppo, Executor& exec) {
  const int envs = env.num_envs();
  if (ppo.one_hot_rows) {
    std::vector<int32_t> cols(static_cast<size_t>(envs));
    if (const auto* hot = env.capability<OneHotObservations>()) {
      hot->one_hot_columns(cols);  // a collective on a DistributedVecEnv
      return std::make_unique<OneHotEncoding>(ac, ppo.rollout_steps, envs, ppo.chunk_rows, exec);
    }
  }
  return make_dense_encoding(ac, ppo.rollout_steps, envs, ppo.chunk_rows, exec);
}

}  // namespace ige::train
