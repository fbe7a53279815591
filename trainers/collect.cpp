// PpoTrainer's collection: every env step of training (the staggered starts and the rollouts),
// with the observation encoding's reads of the env. ppo.cpp holds the loop.
#include <algorithm>

#include "engine/error.hpp"
#include "trainers/ppo.hpp"

namespace ige::train {
namespace {

// The column of a one-hot row's 1 (-1: all 0); a row that is not one-hot is the env's bug.
int32_t one_hot_column(std::span<const float> row) {
  int32_t hot = -1;
  for (size_t j = 0; j < row.size(); ++j) {
    if (row[j] == 0.0f) continue;
    IGE_ASSERT(row[j] == 1.0f && hot < 0,
               "a final observation of a one-hot env (OneHotObservations) is not one-hot");
    hot = static_cast<int32_t>(j);
  }
  return hot;
}

}  // namespace

void PpoTrainer::stagger() {
  const int steps =
      config_.ppo.stagger_steps == -1 ? env_.task().max_episode_steps : config_.ppo.stagger_steps;
  if (config_.ppo.stagger_steps == -1 && steps <= 0)
    throw UsageError("--stagger-steps -1: the scene states no longest episode; give a number");
  if (steps <= 0) return;
  // Env i's own stream (its global index), so the starts do not depend on threads or ranks.
  std::vector<Pcg32> streams;
  std::vector<int> restart_at(static_cast<size_t>(num_envs_));
  for (int i = 0; i < num_envs_; ++i) {
    streams.push_back(Pcg32::from(config_.seed ^ 0x57A66E, static_cast<uint64_t>(i)));
    restart_at[static_cast<size_t>(i)] =
        static_cast<int>(streams.back().below(static_cast<uint32_t>(steps)));
  }
  std::vector<int32_t> actions(static_cast<size_t>(num_envs_));
  for (int t = 0; t < steps; ++t) {
    for (size_t i = 0; i < actions.size(); ++i)
      actions[i] = static_cast<int32_t>(streams[i].below(static_cast<uint32_t>(num_actions_)));
    env_.step(actions);
    auto rew = env_.rewards();
    auto term = env_.terminated(), trunc = env_.truncated();
    for (int i = 0; i < num_envs_; ++i) {
      const size_t u = static_cast<size_t>(i);
      episode_returns_[u] = term[u] | trunc[u] ? 0.0 : episode_returns_[u] + rew[u];
      episode_lengths_[u] = term[u] | trunc[u] ? 0 : episode_lengths_[u] + 1;
      if (restart_at[u] == t) {
        env_.reset_next(i);
        episode_returns_[u] = 0;
        episode_lengths_[u] = 0;
      }
    }
  }
}

void PpoTrainer::collect(float progress) {
  const size_t n = static_cast<size_t>(num_envs_), d = static_cast<size_t>(obs_dim_);
  const size_t a = static_cast<size_t>(num_actions_), h = static_cast<size_t>(value_heads_);
  RolloutBuffer& b = rollout_;
  rollout_episodes_ = RolloutEpisodes{};
  for (const auto& m : modules_)
    if (m->decays())
      intrinsic_weight_ = std::max(0.0, 1.0 - progress / config_.intrinsic.decay_fraction);
  for (int t = 0; t < rollout_steps_; ++t) {
    const size_t row0 = b.row(t, 0);
    auto raw = env_.observations();
    auto t0 = Clock::now();
    encoding_->forward_step(env_, t, model_, forward_work_,
                            std::span<float>(b.logits.data() + row0 * a, n * a),
                            std::span<float>(b.values.data() + row0 * h, n * h), comm_);
    // Sampling: env i always draws from its own stream, so the split over threads is free.
    exec_.parallel_for(num_envs_, 256, [&](int lo, int hi) {
      for (int i = lo; i < hi; ++i) {
        const size_t k = row0 + static_cast<size_t>(i);
        const float u = action_streams_[static_cast<size_t>(i)].uniform();
        b.actions[k] = sample_softmax(b.logits.data() + k * a, num_actions_, u, &b.log_probs[k]);
      }
    });
    times_.inference += since(t0);
    const std::span<const int32_t> actions(b.actions.data() + row0, n);
    if (modules_need_keys_)
      require<StateKeys>(env_, "the intrinsic modules (count, IGE-LLM)").state_keys(state_keys_);
    for (size_t m = 0; m < modules_.size(); ++m) {
      const auto tm = Clock::now();
      modules_[m]->on_step(StepView{env_, t, state_keys_, actions}, exec_,
                           std::span<float>(b.bonuses[m].data() + row0, n));
      seconds_of(*modules_[m]) += since(tm);
    }
    if (modules_one_hot_)
      modules_one_hot_->one_hot_columns(std::span<int32_t>(b.hot.data() + row0, n));
    else if (modules_need_obs_)
      std::copy(raw.begin(), raw.end(), b.observations.begin() + static_cast<ptrdiff_t>(row0 * d));

    t0 = Clock::now();
    env_.step(actions);
    times_.env += since(t0);

    auto rew = env_.rewards();
    auto term = env_.terminated(), trunc = env_.truncated();
    truncated_envs_.clear();
    for (int i = 0; i < num_envs_; ++i) {
      const size_t k = row0 + static_cast<size_t>(i), u = static_cast<size_t>(i);
      b.extrinsic_rewards[k] = rew[u];
      b.extrinsic_bootstrap[k] = 0;
      if (value_heads_ == 2) b.intrinsic_bootstrap[k] = 0;
      b.dones[k] = term[u] | trunc[u];
      episode_returns_[u] += rew[u];
      ++episode_lengths_[u];
      if (b.dones[k]) {
        const double ret = env_.normalized_return(episode_returns_[u]);
        train_return_sum_ += ret;
        ++train_episodes_;
        rollout_episodes_.return_sum += ret;
        rollout_episodes_.length_sum += static_cast<double>(episode_lengths_[u]);
        ++rollout_episodes_.count;
        episode_returns_[u] = 0;
        episode_lengths_[u] = 0;
        if (trunc[u] && !term[u]) truncated_envs_.push_back(i);
      }
    }
    if (modules_one_hot_) {
      // s_{t+1}'s column, or that of the episode's final observation where it ended (a dense row:
      // the env gives final observations as floats; one row per ended episode).
      modules_one_hot_->one_hot_columns(std::span<int32_t>(b.next_hot.data() + row0, n));
      auto fin = env_.final_observations();
      for (size_t i = 0; i < n; ++i)
        if (b.dones[row0 + i]) b.next_hot[row0 + i] = one_hot_column(fin.subspan(i * d, d));
    } else if (modules_need_obs_) {
      // s_{t+1}: the next observation, or the episode's final one where it ended.
      auto next = env_.observations();
      auto fin = env_.final_observations();
      float* dst = b.next_observations.data() + row0 * d;
      std::copy(next.begin(), next.end(), dst);
      for (size_t i = 0; i < n; ++i)
        if (b.dones[row0 + i])
          std::copy_n(fin.begin() + static_cast<ptrdiff_t>(i * d), d, dst + i * d);
    }
    if (!truncated_envs_.empty()) bootstrap_truncated(t);
  }
  // V(s_T) for the bootstrap of the last step.
  const auto t0 = Clock::now();
  encoding_->forward_next(env_, model_, forward_work_, next_logits_, b.next_values, comm_);
  times_.inference += since(t0);
}

void PpoTrainer::bootstrap_truncated(int step) {
  // A time limit is not a real end: bootstrap with the value of the final observation (its
  // dense row: the env gives final observations as floats).
  const auto t0 = Clock::now();
  const size_t d = static_cast<size_t>(obs_dim_), h = static_cast<size_t>(value_heads_);
  const int m = static_cast<int>(truncated_envs_.size());
  auto fin = env_.final_observations();
  truncated_raw_.resize(static_cast<size_t>(m) * d);
  for (size_t j = 0; j < truncated_envs_.size(); ++j)
    std::copy_n(fin.begin() + static_cast<ptrdiff_t>(static_cast<size_t>(truncated_envs_[j]) * d),
                d, truncated_raw_.begin() + static_cast<ptrdiff_t>(j * d));
  truncated_normed_.resize(truncated_raw_.size());
  truncated_values_.resize(static_cast<size_t>(m) * h);
  truncated_logits_.resize(static_cast<size_t>(m) * static_cast<size_t>(num_actions_));
  model_.normalize(truncated_raw_, static_cast<size_t>(m), truncated_normed_);
  forward_batch(model_, truncated_normed_, m, config_.ppo.chunk_rows, exec_, truncated_work_,
                truncated_logits_, truncated_values_);
  // The intrinsic head bootstraps too when its return ends with the episode; a non-episodic
  // one runs on into the next episode's first state (no bootstrap needed).
  for (size_t j = 0; j < truncated_envs_.size(); ++j) {
    const size_t k = rollout_.row(step, truncated_envs_[j]), v = j * h;
    rollout_.extrinsic_bootstrap[k] = static_cast<float>(config_.ppo.gamma) * truncated_values_[v];
    if (value_heads_ == 2 && config_.ppo.intrinsic_episodic)
      rollout_.intrinsic_bootstrap[k] =
          static_cast<float>(config_.ppo.gamma_intrinsic) * truncated_values_[v + 1];
  }
  times_.inference += since(t0);
}

}  // namespace ige::train
