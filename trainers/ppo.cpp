// PpoTrainer's loop: the schedule of updates (collect -> advantages -> learner -> modules),
// evaluation and metrics through Hooks, and the training state. collect.cpp holds the
// collection.
#include "trainers/ppo.hpp"

#include <algorithm>
#include <cmath>

#include "engine/error.hpp"
#include "systems/llm/rating_service.hpp"

namespace ige::train {
PpoTrainer::PpoTrainer(VecEnv& env, VecEnv* eval_env, const TrainConfig& config, Executor& exec,
                       std::vector<std::unique_ptr<IntrinsicModule>> modules,
                       llm::RatingService* ratings)
    : env_(env),
      eval_env_(eval_env),
      config_(config),
      exec_(exec),
      modules_(std::move(modules)),
      rating_service_(ratings) {
  validate(config_);
  if (env_.action_space().kind != Space::Kind::kDiscrete)
    throw UsageError("--scene: PPO here trains discrete action spaces only");
  if (env_.action_space().n > 64) throw UsageError("--scene: at most 64 discrete actions");
  const PpoConfig& ppo = config_.ppo;
  num_envs_ = env_.num_envs();
  rollout_steps_ = ppo.rollout_steps;
  obs_dim_ = static_cast<int>(env_.obs_dim());
  num_actions_ = env_.action_space().n;
  IGE_ASSERT(num_envs_ == ppo.num_envs, "env count must match ppo.num_envs");
  value_heads_ = ppo.intrinsic_head ? 2 : 1;
  model_ = ActorCritic(obs_dim_, num_actions_, ppo.hidden, ppo.norm_obs,
                       static_cast<float>(ppo.obs_clip), value_heads_);
  model_.init(config_.seed);
  bool all_read_one_hot = true;
  for (auto& m : modules_) {
    modules_need_keys_ = modules_need_keys_ || m->needs_keys();
    modules_need_obs_ = modules_need_obs_ || m->needs_obs();
    all_read_one_hot = all_read_one_hot && (!m->needs_obs() || m->reads_one_hot());
  }
  if (modules_need_obs_ && all_read_one_hot && ppo.one_hot_rows)
    modules_one_hot_ = env_.capability<OneHotObservations>();
  encoding_ = make_encoding(env_, model_, ppo, exec_);
  rollout_ = RolloutBuffer(rollout_steps_, num_envs_, obs_dim_, num_actions_, value_heads_,
                           modules_.size(), modules_need_obs_, modules_one_hot_ != nullptr);
  learner_ = std::make_unique<PpoLearner>(ppo, model_, *encoding_, exec_, rollout_.rows());
  const size_t n = static_cast<size_t>(num_envs_);
  state_keys_.resize(n);
  next_logits_.resize(n * static_cast<size_t>(num_actions_));
  episode_returns_.assign(n, 0.0);
  episode_lengths_.assign(n, 0);
  for (int i = 0; i < num_envs_; ++i)
    action_streams_.push_back(Pcg32::from(config_.seed ^ 0x5A3B1E, static_cast<uint64_t>(i)));
  update_stream_ = Pcg32::from(config_.seed, 0x0BDA7E);
}

double& PpoTrainer::seconds_of(const IntrinsicModule& m) {
  return m.kind() == IntrinsicKind::kIgeLlm ? times_.llm : times_.intrinsic;
}

RolloutView PpoTrainer::rollout_view() const {
  const RolloutBuffer& b = rollout_;
  return RolloutView{b.steps,        b.num_envs,          b.obs_dim, b.num_actions,
                     b.observations, b.next_observations, b.actions, b.dones,
                     b.hot,          b.next_hot};
}

void PpoTrainer::compute_advantages() {
  const RolloutView view = rollout_view();
  for (size_t m = 0; m < modules_.size(); ++m) {
    const auto t0 = Clock::now();
    modules_[m]->on_rollout(view, exec_, rollout_.bonuses[m]);
    seconds_of(*modules_[m]) += since(t0);
  }
  // lambda_k w_k: w_i for the modules that decay, 1 for the others.
  std::vector<double> weights;
  for (const auto& m : modules_)
    weights.push_back(m->lambda() * (m->decays() ? intrinsic_weight_ : 1.0));
  rollout_.combine_rewards(weights, intrinsic_sum_);
  intrinsic_rows_ += static_cast<int64_t>(rollout_.rows());
  rollout_.compute_advantages(config_.ppo, exec_);
}

UpdateStats PpoTrainer::update_stats(int64_t update, float lr, double explained_variance,
                                     double wall_s) const {
  UpdateStats s;
  s.update = update + 1;
  s.env_steps = env_steps_done_;
  const LossSums& l = learner_->loss_sums();
  const double n = std::max(1.0, l.samples);
  s.policy_loss = l.policy / n;
  s.value_loss = 0.5 * l.value_sq / n;
  s.value_loss_intrinsic = value_heads_ == 2 ? 0.5 * l.value_sq_intrinsic / n : UpdateStats::kNaN;
  s.entropy = l.entropy / n;
  s.approx_kl = l.kl / n;
  s.clip_fraction = l.clipped / n;
  s.explained_variance = explained_variance;
  s.learning_rate = lr;
  s.sps = wall_s > 0 ? static_cast<double>(rollout_.rows()) / wall_s : 0;
  const RolloutEpisodes& e = rollout_episodes_;
  if (e.count > 0) {
    s.episode_return = e.return_sum / static_cast<double>(e.count);
    s.episode_length = e.length_sum / static_cast<double>(e.count);
  }
  s.episodes = e.count;
  return s;
}

MetricsRow PpoTrainer::make_row(double wall) {
  MetricsRow r;
  r.env_steps = env_steps_done_;
  r.wall_s = wall;
  r.sps = wall > 0 ? static_cast<double>(env_steps_done_) / wall : 0;
  r.train_return = train_episodes_ ? train_return_sum_ / static_cast<double>(train_episodes_) : 0;
  r.intrinsic_mean = intrinsic_rows_ ? intrinsic_sum_ / static_cast<double>(intrinsic_rows_) : 0;
  bool any_decays = false;
  for (auto& m : modules_) any_decays = any_decays || m->decays();
  r.w_i = any_decays ? intrinsic_weight_ : 0;
  for (auto& m : modules_) m->report(r);
  train_return_sum_ = 0, train_episodes_ = 0, intrinsic_sum_ = 0, intrinsic_rows_ = 0;
  return r;
}

MetricsRow PpoTrainer::evaluate_now(double wall_s) {
  MetricsRow row = make_row(wall_s);
  if (!eval_env_) return row;
  const uint64_t seed = config_.seed + 1000003;
  EvalResult e = evaluate_greedy(model_, *eval_env_, seed, exec_, config_.ppo.chunk_rows);
  row.eval_return = e.mean_return;
  row.eval_success = e.success;
  row.eval_progress = e.progress;
  if (config_.eval_sample) {
    e = evaluate_sampled(model_, *eval_env_, seed, exec_, config_.ppo.chunk_rows);
    row.eval_return_sample = e.mean_return;
    row.eval_success_sample = e.success;
    row.eval_progress_sample = e.progress;
  } else {
    row.eval_return_sample = row.eval_success_sample = row.eval_progress_sample = std::nan("");
  }
  return row;
}

void PpoTrainer::train(const Hooks& hooks) {
  // A resumed run's clock goes on from the seconds the saved one had spent.
  const auto start = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(resumed_ ? times_.total : 0));
  const int64_t per_update = rollout_.rows();
  const int64_t updates = std::max<int64_t>(1, (config_.env_steps + per_update - 1) / per_update);
  const int64_t total = updates * per_update;
  const int64_t eval_every = std::max<int64_t>(per_update, total / config_.evals);
  int64_t next_eval = eval_every;
  if (!resumed_) {
    env_.reset(config_.seed);
    stagger();
    env_steps_done_ = 0;
  }
  const int64_t first = env_steps_done_ / per_update;
  want_update_stats_ = static_cast<bool>(hooks.on_update_stats) || (comm_ && comm_->size() > 1);
  while (next_eval <= env_steps_done_) next_eval += eval_every;
  for (int64_t u = first; u < updates; ++u) {
    const float progress =
        static_cast<float>(static_cast<double>(env_steps_done_) / static_cast<double>(total));
    const float lr = static_cast<float>(
        config_.ppo.anneal_lr
            ? config_.ppo.lr * (1.0 - static_cast<double>(u) / static_cast<double>(updates))
            : config_.ppo.lr);
    const auto update_start = Clock::now();
    collect(progress);
    auto t0 = Clock::now();
    compute_advantages();
    const double explained_variance = want_update_stats_ ? rollout_.explained_variance() : 0.0;
    learner_->update(rollout_, lr, update_stream_, comm_, want_update_stats_);
    const RolloutView view = rollout_view();
    for (auto& m : modules_) m->update(view, exec_, update_stream_, progress);
    times_.update += since(t0);
    const double update_wall = since(update_start);
    env_steps_done_ += per_update;
    if (hooks.on_update) hooks.on_update(env_steps_done_, total);
    if (hooks.on_update_stats)
      hooks.on_update_stats(update_stats(u, lr, explained_variance, update_wall));
    if (env_steps_done_ >= next_eval || u + 1 == updates) {
      while (next_eval <= env_steps_done_) next_eval += eval_every;
      t0 = Clock::now();
      MetricsRow row = evaluate_now(since(start));
      times_.eval += since(t0);
      history_.push_back(row);
      if (hooks.on_eval) hooks.on_eval(row);
    }
    times_.total = since(start);
    if (hooks.on_boundary) hooks.on_boundary(u + 1);
  }
  times_.total = since(start);
}

namespace {
// 2: each env's episode length (episode_lengths_) after the episode returns. 3: MetricsRow's
// eval_progress and eval_progress_sample.
constexpr uint64_t kStateVersion = 3;
}  // namespace

void PpoTrainer::save_state(ByteWriter& w) const {
  w.put<uint64_t>(kStateVersion);
  w.put<int64_t>(env_steps_done_);
  train::save_state(w, model_.actor);
  train::save_state(w, model_.critic);
  train::save_state(w, model_.obs_rms);
  train::save_state(w, learner_->actor_adam());
  train::save_state(w, learner_->critic_adam());
  w.put_vec(action_streams_);
  w.put(update_stream_);
  w.put_vec(episode_returns_);
  w.put_vec(episode_lengths_);
  w.put(intrinsic_weight_);
  w.put(train_return_sum_);
  w.put(intrinsic_sum_);
  w.put(train_episodes_);
  w.put(intrinsic_rows_);
  w.put(times_);
  w.put_vec(history_);
  w.put<uint64_t>(modules_.size());
  for (const auto& m : modules_) {
    w.put_string(m->name());
    m->save_state(w);
  }
  w.put<uint8_t>(rating_service_ != nullptr);
  if (rating_service_) rating_service_->save_state(w);
  require<Snapshots>(env_, "a resume file").save_state(w);
}

void PpoTrainer::load_state(ByteReader& r) {
  if (r.get<uint64_t>() != kStateVersion) r.fail("it was written by another version of ige");
  env_steps_done_ = r.get<int64_t>();
  const int64_t per = static_cast<int64_t>(rollout_.rows());
  if (env_steps_done_ < 0 || env_steps_done_ % per != 0)
    r.fail("its step count is not an update boundary");
  train::load_state(r, model_.actor, "the actor");
  train::load_state(r, model_.critic, "the critic");
  train::load_state(r, model_.obs_rms, "the observation normaliser");
  train::load_state(r, learner_->actor_adam(), "the actor's optimiser");
  train::load_state(r, learner_->critic_adam(), "the critic's optimiser");
  r.get_into(std::span<Pcg32>(action_streams_), "the envs' sampling streams");
  update_stream_ = r.get<Pcg32>();
  r.get_into(std::span<double>(episode_returns_), "the episode returns");
  r.get_into(std::span<int64_t>(episode_lengths_), "the episode lengths");
  intrinsic_weight_ = r.get<double>();
  train_return_sum_ = r.get<double>();
  intrinsic_sum_ = r.get<double>();
  train_episodes_ = r.get<int64_t>();
  intrinsic_rows_ = r.get<int64_t>();
  times_ = r.get<TimeShares>();
  r.get_vec(history_);
  if (r.get<uint64_t>() != modules_.size()) r.fail("it has other intrinsic modules");
  for (auto& m : modules_) {
    if (r.get_string() != m->name()) r.fail("it has other intrinsic modules");
    m->load_state(r);
  }
  if ((r.get<uint8_t>() != 0) != (rating_service_ != nullptr))
    r.fail("its run used the LLM otherwise");
  if (rating_service_) rating_service_->load_state(r);
  require<Snapshots>(env_, "a resume file").load_state(r);
  if (!r.at_end()) r.fail("it has bytes past the end");
  resumed_ = true;
  encoding_->restored(model_, learner_->actor_adam(), learner_->critic_adam());
}

}  // namespace ige::train
