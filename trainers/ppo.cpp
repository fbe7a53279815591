#include "trainers/ppo.hpp"

#include <algorithm>
#include <cmath>

#include "engine/error.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/chunked.hpp"

namespace ige::train {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

EvalResult evaluate_episodes(VecEnv& env, uint64_t seed,
                             const std::function<void(std::span<int32_t>)>& choose) {
  const int n = env.num_envs();
  env.reset(seed);
  std::vector<int32_t> act(static_cast<size_t>(n));
  std::vector<double> ret(static_cast<size_t>(n), 0.0);
  std::vector<uint8_t> finished(static_cast<size_t>(n), 0);
  double sum = 0, succ = 0, prog = 0;
  int done_count = 0;
  const int max_t = env.task().max_episode_steps > 0 ? env.task().max_episode_steps + 1 : 100000;
  for (int t = 0; t < max_t && done_count < n; ++t) {
    choose(act);
    env.step(act);
    auto rew = env.rewards();
    auto term = env.terminated(), trunc = env.truncated();
    for (size_t i = 0; i < static_cast<size_t>(n); ++i) {
      if (finished[i]) continue;
      ret[i] += rew[i];
      if (term[i] | trunc[i]) {
        finished[i] = 1;
        ++done_count;
        sum += env.normalized_return(ret[i]);
        succ += env.is_success(static_cast<int>(i), ret[i]) ? 1 : 0;
        prog += env.progress(static_cast<int>(i));  // NaN when the scene has none
      }
    }
  }
  for (size_t i = 0; i < static_cast<size_t>(n); ++i)
    if (!finished[i]) {
      sum += env.normalized_return(ret[i]);
      prog += env.progress(static_cast<int>(i));  // the episode so far
    }
  EvalResult r;
  r.episodes = n;
  r.mean_return = sum / n;
  r.success = succ / n;
  r.progress = prog / n;
  return r;
}

namespace {
// The policy's episodes on `env` (evaluate_episodes), `pick` turning each step's logits [n x a]
// into actions.
EvalResult evaluate_policy(
    const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec, int chunk_rows,
    const std::function<void(std::span<const float> logits, std::span<int32_t> act)>& pick) {
  const int n = env.num_envs(), d = static_cast<int>(env.obs_dim()), a = ac.num_actions;
  FloatVec obs(static_cast<size_t>(n) * d), logits(static_cast<size_t>(n) * a), vals;
  ForwardWork work;
  return evaluate_episodes(env, seed, [&](std::span<int32_t> act) {
    ac.normalize(env.observations(), static_cast<size_t>(n), obs);
    forward_batch(ac, obs, n, chunk_rows, exec, work, logits, vals, false);
    pick(logits, act);
  });
}
}  // namespace

EvalResult evaluate_greedy(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                           int chunk_rows) {
  const int n = env.num_envs(), a = ac.num_actions;
  return evaluate_policy(ac, env, seed, exec, chunk_rows,
                         [&](std::span<const float> logits, std::span<int32_t> act) {
                           greedy_actions(logits, n, a, act);
                         });
}

EvalResult evaluate_sampled(const ActorCritic& ac, VecEnv& env, uint64_t seed, Executor& exec,
                            int chunk_rows) {
  const size_t a = static_cast<size_t>(ac.num_actions);
  std::vector<Pcg32> rng;
  for (int i = 0; i < env.num_envs(); ++i)
    rng.push_back(Pcg32::from(seed ^ 0x5A3D1E0F2C4B6A79ull, static_cast<uint64_t>(i)));
  return evaluate_policy(
      ac, env, seed, exec, chunk_rows, [&](std::span<const float> logits, std::span<int32_t> act) {
        for (size_t u = 0; u < act.size(); ++u) {
          float logp = 0;
          act[u] = sample_softmax(logits.data() + u * a, ac.num_actions, rng[u].uniform(), &logp);
        }
      });
}

PpoTrainer::PpoTrainer(VecEnv& env, VecEnv* eval_env, const TrainConfig& config, Executor& exec,
                       std::vector<std::unique_ptr<IntrinsicModule>> modules,
                       llm::RatingService* ratings)
    : env_(env),
      eval_env_(eval_env),
      cfg_(config),
      exec_(exec),
      modules_(std::move(modules)),
      ratings_(ratings) {
  validate(cfg_);
  if (env_.action_space().kind != Space::Kind::kDiscrete)
    throw UsageError("--scene: PPO here trains discrete action spaces only");
  if (env_.action_space().n > 64) throw UsageError("--scene: at most 64 discrete actions");
  n_ = env_.num_envs();
  t_ = cfg_.ppo.rollout_steps;
  d_ = static_cast<int>(env_.obs_dim());
  a_ = env_.action_space().n;
  IGE_ASSERT(n_ == cfg_.ppo.num_envs, "env count must match ppo.num_envs");
  heads_ = cfg_.ppo.intrinsic_head ? 2 : 1;
  ac_ = ActorCritic(d_, a_, cfg_.ppo.hidden, cfg_.ppo.norm_obs,
                    static_cast<float>(cfg_.ppo.obs_clip), heads_);
  ac_.init(cfg_.seed);
  adam_actor_ = Adam(ac_.actor.num_params());
  adam_critic_ = Adam(ac_.critic.num_params());
  for (auto& m : modules_) {
    need_keys_ = need_keys_ || m->needs_keys();
    need_obs_ = need_obs_ || m->needs_obs();
  }
  const size_t rows = static_cast<size_t>(n_) * t_;
  if (cfg_.ppo.one_hot_rows) {
    next_col_.resize(static_cast<size_t>(n_));
    if (const auto* hot = env_.capability<OneHotObservations>()) {
      hot->one_hot_columns(next_col_);  // a collective on a DistributedVecEnv
      hot_ = true;
    }
  }
  if (hot_) {
    hot_base_.resize(t_, d_);
    step_base_.resize(1, d_);
    hot_col_.resize(rows), hot_val_.resize(rows);
    zero_group_.assign(static_cast<size_t>(n_), 0);
    seen_.assign(static_cast<size_t>(d_), 0);
    rebuild_ranges();  // no column yet: Adam and the norm still take every other parameter
    next_val_.resize(static_cast<size_t>(n_)), one_val_.resize(static_cast<size_t>(d_));
  } else {
    obs_.resize(rows * d_);
    next_obs_n_.resize(static_cast<size_t>(n_) * d_);
    // Dense rows: Adam and the norm take every parameter.
    const size_t na = ac_.actor.num_params(), nc = ac_.critic.num_params();
    ranges_a_ = {{0, na}}, ranges_c_ = {{0, nc}}, ranges_grad_ = {{0, na + nc}};
  }
  logits_.resize(rows * a_);
  const size_t h = static_cast<size_t>(heads_);
  logp_.resize(rows), values_.resize(rows * h), rew_e_.resize(rows), boot_.resize(rows);
  rew_.resize(rows), adv_.resize(rows), ret_.resize(rows * h), act_.resize(rows);
  done_.resize(rows);
  if (heads_ == 2) rew_i_.resize(rows), boot_i_.resize(rows), adv_i_.resize(rows);
  if (need_obs_) raw_obs_.resize(rows * d_), raw_next_.resize(rows * d_);
  bonus_.assign(modules_.size(), FloatVec(rows, 0.0f));
  keys_.resize(static_cast<size_t>(n_));
  next_value_.resize(static_cast<size_t>(n_) * h);
  step_logits_.resize(static_cast<size_t>(n_) * a_);
  ep_ret_.assign(static_cast<size_t>(n_), 0.0);
  ep_len_.assign(static_cast<size_t>(n_), 0);
  for (int i = 0; i < n_; ++i)
    env_rng_.push_back(Pcg32::from(cfg_.seed ^ 0x5A3B1E, static_cast<uint64_t>(i)));
  rng_ = Pcg32::from(cfg_.seed, 0x0BDA7E);
  tail_a_ = ac_.actor.num_params() + ac_.critic.num_params();
  tail_c_ =
      tail_a_ + (hot_ ? static_cast<size_t>(t_) * static_cast<size_t>(ac_.actor.sizes()[1]) : 0);
  grad_.resize(tail_c_ +
               (hot_ ? static_cast<size_t>(t_) * static_cast<size_t>(ac_.critic.sizes()[1]) : 0));
  idx_.resize(rows);
}

void PpoTrainer::stagger() {
  const int w =
      cfg_.ppo.stagger_steps == -1 ? env_.task().max_episode_steps : cfg_.ppo.stagger_steps;
  if (cfg_.ppo.stagger_steps == -1 && w <= 0)
    throw UsageError("--stagger-steps -1: the scene states no longest episode; give a number");
  if (w <= 0) return;
  // Env i's own stream (its global index), so the starts do not depend on threads or ranks.
  std::vector<Pcg32> rng;
  std::vector<int> cut(static_cast<size_t>(n_));
  for (int i = 0; i < n_; ++i) {
    rng.push_back(Pcg32::from(cfg_.seed ^ 0x57A66E, static_cast<uint64_t>(i)));
    cut[static_cast<size_t>(i)] = static_cast<int>(rng.back().below(static_cast<uint32_t>(w)));
  }
  std::vector<int32_t> act(static_cast<size_t>(n_));
  for (int t = 0; t < w; ++t) {
    for (size_t i = 0; i < act.size(); ++i)
      act[i] = static_cast<int32_t>(rng[i].below(static_cast<uint32_t>(a_)));
    env_.step(act);
    auto rew = env_.rewards();
    auto term = env_.terminated(), trunc = env_.truncated();
    for (int i = 0; i < n_; ++i) {
      const size_t u = static_cast<size_t>(i);
      ep_ret_[u] = term[u] | trunc[u] ? 0.0 : ep_ret_[u] + rew[u];
      ep_len_[u] = term[u] | trunc[u] ? 0 : ep_len_[u] + 1;
      if (cut[u] == t) {
        env_.reset_next(i);
        ep_ret_[u] = 0;
        ep_len_[u] = 0;
      }
    }
  }
}

void PpoTrainer::collect(float progress) {
  const size_t nd = static_cast<size_t>(n_) * d_;
  auto t0 = Clock::now();
  ep_ret_sum_ = 0, ep_len_sum_ = 0, ep_count_ = 0;
  for (size_t m = 0; m < modules_.size(); ++m)
    if (decays(*modules_[m]))
      w_now_ = std::max(0.0, 1.0 - progress / cfg_.intrinsic.decay_fraction);
  for (int t = 0; t < t_; ++t) {
    const size_t row0 = static_cast<size_t>(t) * n_;
    auto raw = env_.observations();
    t0 = Clock::now();
    const std::span<float> step_logits(logits_.data() + row0 * a_, static_cast<size_t>(n_) * a_);
    const std::span<float> step_values(values_.data() + row0 * heads_,
                                       static_cast<size_t>(n_) * heads_);
    if (hot_) {
      const std::span<int32_t> cols(hot_col_.data() + row0, static_cast<size_t>(n_));
      const std::span<float> vals(hot_val_.data() + row0, static_cast<size_t>(n_));
      one_hot_rows_now(cols, vals, true);
      mark_active(cols);
      hot_base_.row(t) = step_base_.row(0);
      forward_batch(ac_, OneHotRows{&step_base_, zero_group_, cols, vals, &active_},
                    cfg_.ppo.chunk_rows, exec_, fwork_, step_logits, step_values, true, comm_);
    } else {
      if (ac_.norm_obs) ac_.obs_rms.update(raw, static_cast<size_t>(n_));
      std::span<float> on(obs_.data() + row0 * d_, nd);
      ac_.normalize(raw, static_cast<size_t>(n_), on);
      forward_batch(ac_, on, n_, cfg_.ppo.chunk_rows, exec_, fwork_, step_logits, step_values, true,
                    comm_);
    }
    // Sampling: env i always draws from its own stream, so the split over threads is free.
    exec_.parallel_for(n_, 256, [&](int b, int e) {
      for (int i = b; i < e; ++i) {
        size_t k = row0 + static_cast<size_t>(i);
        float u = env_rng_[static_cast<size_t>(i)].uniform();
        act_[k] = sample_softmax(logits_.data() + k * a_, a_, u, &logp_[k]);
      }
    });
    times_.inference += since(t0);
    std::span<const int32_t> acts(act_.data() + row0, static_cast<size_t>(n_));
    if (need_keys_)
      require<StateKeys>(env_, "the intrinsic modules (count, IGE-LLM)").state_keys(keys_);
    for (size_t m = 0; m < modules_.size(); ++m) {
      auto tm = Clock::now();
      modules_[m]->on_step(StepView{env_, t, keys_, acts}, exec_,
                           std::span<float>(bonus_[m].data() + row0, static_cast<size_t>(n_)));
      (modules_[m]->name() == "ige" ? times_.llm : times_.intrinsic) += since(tm);
    }
    if (need_obs_)
      std::copy(raw.begin(), raw.end(), raw_obs_.begin() + static_cast<ptrdiff_t>(row0 * d_));

    t0 = Clock::now();
    env_.step(acts);
    times_.env += since(t0);

    auto rew = env_.rewards();
    auto term = env_.terminated(), trunc = env_.truncated();
    trunc_idx_.clear();
    for (int i = 0; i < n_; ++i) {
      size_t k = row0 + static_cast<size_t>(i);
      rew_e_[k] = rew[static_cast<size_t>(i)];
      boot_[k] = 0;
      if (heads_ == 2) boot_i_[k] = 0;
      done_[k] = term[static_cast<size_t>(i)] | trunc[static_cast<size_t>(i)];
      ep_ret_[static_cast<size_t>(i)] += rew[static_cast<size_t>(i)];
      ++ep_len_[static_cast<size_t>(i)];
      if (done_[k]) {
        const double ret = env_.normalized_return(ep_ret_[static_cast<size_t>(i)]);
        train_ret_sum_ += ret;
        ++train_eps_;
        ep_ret_sum_ += ret;
        ep_len_sum_ += static_cast<double>(ep_len_[static_cast<size_t>(i)]);
        ++ep_count_;
        ep_ret_[static_cast<size_t>(i)] = 0;
        ep_len_[static_cast<size_t>(i)] = 0;
        if (trunc[static_cast<size_t>(i)] && !term[static_cast<size_t>(i)]) trunc_idx_.push_back(i);
      }
    }
    if (need_obs_) {
      auto nx = env_.observations();
      auto fin = env_.final_observations();
      float* dst = raw_next_.data() + row0 * d_;
      std::copy(nx.begin(), nx.end(), dst);
      for (int i = 0; i < n_; ++i)
        if (done_[row0 + static_cast<size_t>(i)])
          std::copy_n(fin.begin() + static_cast<ptrdiff_t>(static_cast<size_t>(i) * d_), d_,
                      dst + static_cast<size_t>(i) * d_);
    }
    // A time limit is not a real end: bootstrap with the value of the final observation.
    if (!trunc_idx_.empty()) {
      t0 = Clock::now();
      const int m = static_cast<int>(trunc_idx_.size());
      auto fin = env_.final_observations();
      FloatVec& raw_rows = trunc_raw_;
      raw_rows.resize(static_cast<size_t>(m) * d_);
      for (int j = 0; j < m; ++j)
        std::copy_n(fin.begin() + static_cast<ptrdiff_t>(
                                      static_cast<size_t>(trunc_idx_[static_cast<size_t>(j)]) * d_),
                    d_, raw_rows.begin() + static_cast<ptrdiff_t>(static_cast<size_t>(j) * d_));
      trunc_obs_.resize(raw_rows.size());
      trunc_vals_.resize(static_cast<size_t>(m) * heads_);
      trunc_logits_.resize(static_cast<size_t>(m) * a_);
      ac_.normalize(raw_rows, static_cast<size_t>(m), trunc_obs_);
      forward_batch(ac_, trunc_obs_, m, cfg_.ppo.chunk_rows, exec_, trunc_work_, trunc_logits_,
                    trunc_vals_);
      // The intrinsic head bootstraps too when its return ends with the episode; a
      // non-episodic one runs on into the next episode's first state (no bootstrap needed).
      for (int j = 0; j < m; ++j) {
        const size_t k = row0 + static_cast<size_t>(trunc_idx_[static_cast<size_t>(j)]);
        const size_t v = static_cast<size_t>(j) * heads_;
        boot_[k] = static_cast<float>(cfg_.ppo.gamma) * trunc_vals_[v];
        if (heads_ == 2 && cfg_.ppo.intrinsic_episodic)
          boot_i_[k] = static_cast<float>(cfg_.ppo.gamma_intrinsic) * trunc_vals_[v + 1];
      }
      times_.inference += since(t0);
    }
  }
  // V(s_T) for the bootstrap of the last step.
  t0 = Clock::now();
  if (hot_) {
    one_hot_rows_now(next_col_, next_val_, false);
    forward_batch(ac_, OneHotRows{&step_base_, zero_group_, next_col_, next_val_, &active_},
                  cfg_.ppo.chunk_rows, exec_, fwork_, step_logits_, next_value_, true, comm_);
  } else {
    ac_.normalize(env_.observations(), static_cast<size_t>(n_), next_obs_n_);
    forward_batch(ac_, next_obs_n_, n_, cfg_.ppo.chunk_rows, exec_, fwork_, step_logits_,
                  next_value_, true, comm_);
  }
  times_.inference += since(t0);
}

void PpoTrainer::mark_active(std::span<const int32_t> cols) {
  bool added = false;
  for (int32_t c : cols)
    if (c >= 0 && !seen_[static_cast<size_t>(c)]) {
      seen_[static_cast<size_t>(c)] = 1;
      active_.push_back(c);
      added = true;
    }
  if (!added) return;
  std::sort(active_.begin(), active_.end());
  rebuild_ranges();
}

void PpoTrainer::rebuild_ranges() {
  auto of = [&](const Mlp& net, std::vector<std::pair<size_t, size_t>>& out) {
    const size_t h = static_cast<size_t>(net.sizes()[1]);
    out.clear();
    for (int32_t c : active_) {
      const size_t lo = static_cast<size_t>(c) * h;
      if (!out.empty() && out.back().second == lo)
        out.back().second = lo + h;
      else
        out.emplace_back(lo, lo + h);
    }
    out.emplace_back(net.first_weight_floats(), net.num_params());
  };
  of(ac_.actor, ranges_a_);
  of(ac_.critic, ranges_c_);
  ranges_grad_ = ranges_a_;
  const size_t na = ac_.actor.num_params();
  for (const auto& [lo, hi] : ranges_c_) ranges_grad_.emplace_back(na + lo, na + hi);
}

void PpoTrainer::one_hot_rows_now(std::span<int32_t> cols, std::span<float> vals,
                                  bool update_stats) {
  require<OneHotObservations>(env_, "the one-hot rows").one_hot_columns(cols);
  const std::span<float> zero(step_base_.row(0).data(), static_cast<size_t>(d_));
  if (ac_.norm_obs) {
    if (update_stats) ac_.obs_rms.update_one_hot(cols);
    ac_.obs_rms.one_hot_values(static_cast<float>(cfg_.ppo.obs_clip), zero, one_val_);
  } else {
    std::fill(zero.begin(), zero.end(), 0.0f);
    std::fill(one_val_.begin(), one_val_.end(), 1.0f);
  }
  for (size_t i = 0; i < cols.size(); ++i)
    vals[i] = cols[i] >= 0 ? one_val_[static_cast<size_t>(cols[i])] : 0.0f;
}

void PpoTrainer::compute_advantages() {
  const size_t rows = static_cast<size_t>(n_) * t_;
  RolloutView view{t_, n_, d_, a_, raw_obs_, raw_next_, act_, done_};
  for (size_t m = 0; m < modules_.size(); ++m) {
    auto t0 = Clock::now();
    modules_[m]->on_rollout(view, exec_, bonus_[m]);
    times_.intrinsic += since(t0);
  }
  for (size_t k = 0; k < rows; ++k) {
    double ri = 0;
    for (size_t m = 0; m < modules_.size(); ++m)
      ri += modules_[m]->lambda() * (decays(*modules_[m]) ? w_now_ : 1.0) * bonus_[m][k];
    if (heads_ == 2) {
      rew_[k] = rew_e_[k] + boot_[k];
      rew_i_[k] = static_cast<float>(ri) + boot_i_[k];
    } else {
      rew_[k] = rew_e_[k] + boot_[k] + static_cast<float>(ri);
    }
    intrinsic_sum_ += ri;
  }
  intrinsic_rows_ += static_cast<int64_t>(rows);
  const float lam = static_cast<float>(cfg_.ppo.gae_lambda);
  GaeRollout r{t_, n_, heads_, values_, next_value_, done_};
  exec_.parallel_for(n_, 256, [&](int b, int e) {
    gae(r, 0, rew_, static_cast<float>(cfg_.ppo.gamma), lam, true, b, e, adv_, ret_);
  });
  if (heads_ == 2) {
    exec_.parallel_for(n_, 256, [&](int b, int e) {
      gae(r, 1, rew_i_, static_cast<float>(cfg_.ppo.gamma_intrinsic), lam,
          cfg_.ppo.intrinsic_episodic, b, e, adv_i_, ret_);
    });
    const float ce = static_cast<float>(cfg_.ppo.adv_coef_extrinsic),
                ci = static_cast<float>(cfg_.ppo.adv_coef_intrinsic);
    for (size_t k = 0; k < rows; ++k) adv_[k] = ce * adv_[k] + ci * adv_i_[k];
  }
}

void gae(const GaeRollout& r, int head, std::span<const float> rew, float gamma, float lambda,
         bool episodic, int env_begin, int env_end, std::span<float> adv, std::span<float> ret) {
  const size_t h = static_cast<size_t>(r.heads), n = static_cast<size_t>(r.num_envs);
  for (int i = env_begin; i < env_end; ++i) {
    float g = 0;
    for (int t = r.steps - 1; t >= 0; --t) {
      const size_t k = static_cast<size_t>(t) * n + static_cast<size_t>(i);
      const size_t kv = k * h + static_cast<size_t>(head);
      const float nextv = t == r.steps - 1 ? r.next_values[static_cast<size_t>(i) * h + head]
                                           : r.values[kv + n * h];
      const float nonterm = episodic && r.done[k] ? 0.0f : 1.0f;
      const float delta = rew[k] + gamma * nextv * nonterm - r.values[kv];
      g = delta + gamma * lambda * nonterm * g;
      adv[k] = g;
      ret[kv] = g + r.values[kv];
    }
  }
}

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

void PpoTrainer::update(float lr) {
  const int rows = n_ * t_;
  const int mbs = cfg_.ppo.minibatches, chunk = cfg_.ppo.chunk_rows;
  const size_t na = ac_.actor.num_params(), nc = ac_.critic.num_params();
  const float clip = static_cast<float>(cfg_.ppo.clip);
  const float ent = static_cast<float>(cfg_.ppo.ent_coef),
              vf = static_cast<float>(cfg_.ppo.vf_coef);
  for (int i = 0; i < rows; ++i) idx_[static_cast<size_t>(i)] = i;
  const bool split = comm_ && comm_->size() > 1;
  stat_chunks_.clear(), stat_mb_chunks_.clear();
  for (int epoch = 0; epoch < cfg_.ppo.epochs; ++epoch) {
    shuffle_indices(idx_, rng_);
    for (int mb = 0; mb < mbs; ++mb) {
      const int lo = static_cast<int>(static_cast<int64_t>(rows) * mb / mbs);
      const int hi = static_cast<int>(static_cast<int64_t>(rows) * (mb + 1) / mbs);
      const int m = hi - lo;
      if (m <= 0) continue;
      double mean = 0, sq = 0;
      for (int j = lo; j < hi; ++j) mean += adv_[static_cast<size_t>(idx_[static_cast<size_t>(j)])];
      mean /= m;
      for (int j = lo; j < hi; ++j) {
        double e = adv_[static_cast<size_t>(idx_[static_cast<size_t>(j)])] - mean;
        sq += e * e;
      }
      const float amean = cfg_.ppo.norm_adv ? static_cast<float>(mean) : 0.0f;
      const float ainv = cfg_.ppo.norm_adv
                             ? static_cast<float>(1.0 / (std::sqrt(sq / std::max(1, m - 1)) + 1e-8))
                             : 1.0f;
      const float inv_m = 1.0f / static_cast<float>(m);
      const size_t chunks = static_cast<size_t>((m + chunk - 1) / chunk);
      if (cwork_.size() < chunks) cwork_.resize(chunks);
      // One-hot rows: what each rollout step's base row gives layer 0, once per minibatch.
      const Mat shared_a = hot_ ? ac_.actor.shared_product(hot_base_, &active_) : Mat();
      const Mat shared_c = hot_ ? ac_.critic.shared_product(hot_base_, &active_) : Mat();
      const size_t ha = static_cast<size_t>(ac_.actor.sizes()[1]) * static_cast<size_t>(t_),
                   hc = static_cast<size_t>(ac_.critic.sizes()[1]) * static_cast<size_t>(t_);
      auto rows_of = [&](const ChunkWork& w) {
        return OneHotRows{&hot_base_, w.step, w.hot, w.value, &active_};
      };
      const std::pair<size_t, size_t> sparse[2] = {{0, ac_.actor.first_weight_floats()},
                                                   {na, na + ac_.critic.first_weight_floats()}};
      const std::span<const std::pair<size_t, size_t>> sparse_blocks =
          hot_ ? std::span<const std::pair<size_t, size_t>>(sparse)
               : std::span<const std::pair<size_t, size_t>>();
      chunked_grad(
          exec_, m, chunk, bufs_, grad_,
          [&](int c, int b0, int n, std::span<float> gbuf) {
            ChunkWork& w = cwork_[static_cast<size_t>(c)];
            w.sums = LossSums{};
            w.step.resize(static_cast<size_t>(n));
            if (hot_) {
              w.hot.resize(static_cast<size_t>(n));
              w.value.resize(static_cast<size_t>(n));
            } else {
              w.x.resize(n, d_);
            }
            for (int i = 0; i < n; ++i) {
              size_t k = static_cast<size_t>(idx_[static_cast<size_t>(lo + b0 + i)]);
              const size_t u = static_cast<size_t>(i);
              // row k was normalised at step k / n_ (the statistics move every step)
              w.step[u] = static_cast<int32_t>(k / static_cast<size_t>(n_));
              if (hot_) {
                w.hot[u] = hot_col_[k];
                w.value[u] = hot_val_[k];
              } else {
                w.x.row(i) = ConstMatMap(obs_.data() + k * d_, 1, d_);
              }
            }
            if (hot_) {
              ac_.actor.forward_one_hot(rows_of(w), shared_a, w.wa);
              ac_.critic.forward_one_hot(rows_of(w), shared_c, w.wc);
            } else {
              ac_.actor.forward(w.x, w.wa, w.step);
              ac_.critic.forward(w.x, w.wc, w.step, &w.wa);
            }
            const Mat& lg = w.wa.h.back();
            const Mat& v = w.wc.h.back();
            w.dl.resize(n, a_);
            w.dv.resize(n, heads_);
            for (int i = 0; i < n; ++i) {
              size_t k = static_cast<size_t>(idx_[static_cast<size_t>(lo + b0 + i)]);
              PpoSample smp;
              smp.logits = lg.row(i).data();  // row-major: the row's logits are contiguous
              smp.num_actions = a_;
              smp.action = act_[k];
              smp.old_logp = logp_[k];
              smp.adv = (adv_[k] - amean) * ainv;
              const size_t kv = k * static_cast<size_t>(heads_);
              smp.value = v(i, 0);
              smp.old_value = values_[kv];
              smp.ret = ret_[kv];
              float* dl = w.dl.row(i).data();
              float dv = 0;
              PpoSampleTerms terms;
              ppo_sample_loss(smp, clip, ent, vf, cfg_.ppo.clip_value, dl, &dv,
                              stats_on_ ? &terms : nullptr);
              for (int j = 0; j < a_; ++j) dl[j] *= inv_m;
              w.dv(i, 0) = dv * inv_m;
              float value_sq_i = 0;
              if (heads_ == 2) {
                ppo_value_loss(v(i, 1), values_[kv + 1], ret_[kv + 1], clip, vf,
                               cfg_.ppo.clip_value, &dv, stats_on_ ? &value_sq_i : nullptr);
                w.dv(i, 1) = dv * inv_m;
              }
              if (stats_on_) {
                LossSums& st = w.sums;
                st.samples += 1;
                st.policy += terms.policy_loss;
                st.value_sq += terms.value_sq;
                st.value_sq_i += value_sq_i;
                st.entropy += terms.entropy;
                st.kl += (static_cast<double>(terms.ratio) - 1.0) - terms.log_ratio;
                st.clipped += std::abs(terms.ratio - 1.0f) > clip ? 1 : 0;
              }
            }
            if (hot_) {
              ac_.actor.backward_one_hot(rows_of(w), w.wa, w.dl, gbuf.subspan(0, na),
                                         gbuf.subspan(tail_a_, ha));
              ac_.critic.backward_one_hot(rows_of(w), w.wc, w.dv, gbuf.subspan(na, nc),
                                          gbuf.subspan(tail_c_, hc));
            } else {
              ac_.actor.backward(w.x, w.wa, w.dl, gbuf.subspan(0, na));
              ac_.critic.backward(w.x, w.wc, w.dv, gbuf.subspan(na, nc));
            }
          },
          comm_, sparse_blocks,
          [&](std::span<float> acc, int c) {
            const ChunkWork& w = cwork_[static_cast<size_t>(c)];
            ac_.actor.add_hot_grad(w.hot, w.wa, acc.subspan(0, na));
            ac_.critic.add_hot_grad(w.hot, w.wc, acc.subspan(na, nc));
          });
      if (stats_on_) {
        // The chunks chunked_grad gave this rank, in chunk order.
        const int cs = static_cast<int>(chunks);
        const int c0 = split ? comm_->first(comm_->rank(), cs) : 0;
        const int c1 = split ? comm_->first(comm_->rank() + 1, cs) : cs;
        for (int c = c0; c < c1; ++c) stat_chunks_.push_back(cwork_[static_cast<size_t>(c)].sums);
        stat_mb_chunks_.push_back(cs);
      }
      const std::span<float> params_grad = std::span<float>(grad_).first(na + nc);
      if (hot_) {
        ac_.actor.add_shared_grad(hot_base_, std::span<const float>(grad_).subspan(tail_a_, ha),
                                  params_grad.first(na), &active_);
        ac_.critic.add_shared_grad(hot_base_, std::span<const float>(grad_).subspan(tail_c_, hc),
                                   params_grad.subspan(na), &active_);
      }
      // ranges_*_: every parameter, less (one-hot rows) the layer-0 rows of no column seen, which
      // are 0 in the gradient and Adam's moments.
      const double norm = l2_norm(params_grad, ranges_grad_);
      if (cfg_.ppo.max_grad_norm > 0 && norm > cfg_.ppo.max_grad_norm) {
        float s = static_cast<float>(cfg_.ppo.max_grad_norm / (norm + 1e-6));
        for (const auto& [b, e] : ranges_grad_)
          for (size_t k = b; k < e; ++k) params_grad[k] *= s;
      }
      adam_actor_.step(ac_.actor.params(), params_grad.first(na), lr, ranges_a_);
      adam_critic_.step(ac_.critic.params(), params_grad.subspan(na), lr, ranges_c_);
    }
  }
  if (!stats_on_) return;
  // The chunk sums of every minibatch in chunk order: one process's order on any threads, and
  // under MPI too (rank r holds chunks [first(r, C), first(r + 1, C)) of each minibatch).
  loss_sums_ = LossSums{};
  if (!split) {
    for (const LossSums& c : stat_chunks_) loss_sums_.add(c);
    return;
  }
  const int ranks = comm_->size();
  std::vector<size_t> count(static_cast<size_t>(ranks), 0), at(static_cast<size_t>(ranks), 0);
  for (int r = 0; r < ranks; ++r)
    for (int cs : stat_mb_chunks_)
      count[static_cast<size_t>(r)] +=
          static_cast<size_t>(comm_->first(r + 1, cs) - comm_->first(r, cs));
  IGE_ASSERT(count[static_cast<size_t>(comm_->rank())] == stat_chunks_.size(),
             "update statistics: chunk count mismatch");
  size_t total = 0;
  for (int r = 0; r < ranks; ++r)
    at[static_cast<size_t>(r)] = total, total += count[static_cast<size_t>(r)];
  std::vector<LossSums> all(total);
  {
    Comm::Kind kind(*comm_, "stats");
    comm_->allgather<LossSums>(stat_chunks_, all, count);
  }
  for (int cs : stat_mb_chunks_)
    for (int r = 0; r < ranks; ++r)
      for (int c = comm_->first(r, cs); c < comm_->first(r + 1, cs); ++c)
        loss_sums_.add(all[at[static_cast<size_t>(r)]++]);
}

double PpoTrainer::explained_variance() const {
  const size_t rows = static_cast<size_t>(n_) * t_, h = static_cast<size_t>(heads_);
  double mr = 0, md = 0;
  for (size_t k = 0; k < rows; ++k) {
    mr += ret_[k * h];
    md += static_cast<double>(ret_[k * h]) - values_[k * h];
  }
  mr /= static_cast<double>(rows), md /= static_cast<double>(rows);
  double vr = 0, vd = 0;
  for (size_t k = 0; k < rows; ++k) {
    const double er = ret_[k * h] - mr, ed = static_cast<double>(ret_[k * h]) - values_[k * h] - md;
    vr += er * er, vd += ed * ed;
  }
  return vr == 0 ? std::nan("") : 1.0 - vd / vr;
}

MetricsRow PpoTrainer::make_row(double wall) {
  MetricsRow r;
  r.env_steps = steps_done_;
  r.wall_s = wall;
  r.sps = wall > 0 ? static_cast<double>(steps_done_) / wall : 0;
  r.train_return = train_eps_ ? train_ret_sum_ / static_cast<double>(train_eps_) : 0;
  r.intrinsic_mean = intrinsic_rows_ ? intrinsic_sum_ / static_cast<double>(intrinsic_rows_) : 0;
  bool any = false;
  for (auto& m : modules_) any = any || decays(*m);
  r.w_i = any ? w_now_ : 0;
  if (ratings_) {
    r.llm_queries = ratings_->counters().queries;
    r.dict_hits = ratings_->counters().hits;
    r.dict_size = ratings_->size();
  }
  train_ret_sum_ = 0, train_eps_ = 0, intrinsic_sum_ = 0, intrinsic_rows_ = 0;
  return r;
}

void PpoTrainer::train(const Hooks& hooks) {
  // A resumed run's clock goes on from the seconds the saved one had spent.
  const auto start = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(resumed_ ? times_.total : 0));
  const int64_t per = static_cast<int64_t>(n_) * t_;
  const int64_t updates = std::max<int64_t>(1, (cfg_.env_steps + per - 1) / per);
  const int64_t total = updates * per;
  const int64_t eval_every = std::max<int64_t>(per, total / cfg_.evals);
  int64_t next_eval = eval_every;
  if (!resumed_) {
    env_.reset(cfg_.seed);
    stagger();
    steps_done_ = 0;
  }
  const int64_t first = steps_done_ / per;
  stats_on_ = static_cast<bool>(hooks.on_update_stats) || (comm_ && comm_->size() > 1);
  while (next_eval <= steps_done_) next_eval += eval_every;
  for (int64_t u = first; u < updates; ++u) {
    const float progress =
        static_cast<float>(static_cast<double>(steps_done_) / static_cast<double>(total));
    const float lr = static_cast<float>(
        cfg_.ppo.anneal_lr
            ? cfg_.ppo.lr * (1.0 - static_cast<double>(u) / static_cast<double>(updates))
            : cfg_.ppo.lr);
    const auto tu = Clock::now();
    collect(progress);
    auto t0 = Clock::now();
    compute_advantages();
    const double ev = stats_on_ ? explained_variance() : 0.0;
    update(lr);
    RolloutView view{t_, n_, d_, a_, raw_obs_, raw_next_, act_, done_};
    for (auto& m : modules_) m->update(view, exec_, rng_, progress);
    times_.update += since(t0);
    const double wall_u = since(tu);
    steps_done_ += per;
    if (hooks.on_update) hooks.on_update(steps_done_, total);
    if (hooks.on_update_stats) {
      UpdateStats s;
      s.update = u + 1;
      s.env_steps = steps_done_;
      const LossSums& l = loss_sums_;
      const double n = std::max(1.0, l.samples);
      s.policy_loss = l.policy / n;
      s.value_loss = 0.5 * l.value_sq / n;
      s.value_loss_intrinsic = heads_ == 2 ? 0.5 * l.value_sq_i / n : UpdateStats::kNaN;
      s.entropy = l.entropy / n;
      s.approx_kl = l.kl / n;
      s.clip_fraction = l.clipped / n;
      s.explained_variance = ev;
      s.learning_rate = lr;
      s.sps = wall_u > 0 ? static_cast<double>(per) / wall_u : 0;
      if (ep_count_ > 0) {
        s.episode_return = ep_ret_sum_ / static_cast<double>(ep_count_);
        s.episode_length = ep_len_sum_ / static_cast<double>(ep_count_);
      }
      s.episodes = ep_count_;
      hooks.on_update_stats(s);
    }
    if (steps_done_ >= next_eval || u + 1 == updates) {
      while (next_eval <= steps_done_) next_eval += eval_every;
      t0 = Clock::now();
      MetricsRow row = make_row(since(start));
      if (eval_env_) {
        EvalResult e =
            evaluate_greedy(ac_, *eval_env_, cfg_.seed + 1000003, exec_, cfg_.ppo.chunk_rows);
        row.eval_return = e.mean_return;
        row.eval_success = e.success;
        row.eval_progress = e.progress;
        if (cfg_.eval_sample) {
          e = evaluate_sampled(ac_, *eval_env_, cfg_.seed + 1000003, exec_, cfg_.ppo.chunk_rows);
          row.eval_return_sample = e.mean_return;
          row.eval_success_sample = e.success;
          row.eval_progress_sample = e.progress;
        } else {
          row.eval_return_sample = row.eval_success_sample = row.eval_progress_sample =
              std::nan("");
        }
      }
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
// 2: each env's episode length (ep_len_) after the episode returns. 3: MetricsRow's
// eval_progress and eval_progress_sample.
constexpr uint64_t kStateVersion = 3;
}  // namespace

void PpoTrainer::save_state(ByteWriter& w) const {
  w.put<uint64_t>(kStateVersion);
  w.put<int64_t>(steps_done_);
  train::save_state(w, ac_.actor);
  train::save_state(w, ac_.critic);
  train::save_state(w, ac_.obs_rms);
  train::save_state(w, adam_actor_);
  train::save_state(w, adam_critic_);
  w.put_vec(env_rng_);
  w.put(rng_);
  w.put_vec(ep_ret_);
  w.put_vec(ep_len_);
  w.put(w_now_);
  w.put(train_ret_sum_);
  w.put(intrinsic_sum_);
  w.put(train_eps_);
  w.put(intrinsic_rows_);
  w.put(times_);
  w.put_vec(history_);
  w.put<uint64_t>(modules_.size());
  for (const auto& m : modules_) {
    w.put_string(m->name());
    m->save_state(w);
  }
  w.put<uint8_t>(ratings_ != nullptr);
  if (ratings_) ratings_->save_state(w);
  require<Snapshots>(env_, "a resume file").save_state(w);
}

void PpoTrainer::load_state(ByteReader& r) {
  if (r.get<uint64_t>() != kStateVersion) r.fail("it was written by another version of ige");
  steps_done_ = r.get<int64_t>();
  const int64_t per = static_cast<int64_t>(n_) * t_;
  if (steps_done_ < 0 || steps_done_ % per != 0) r.fail("its step count is not an update boundary");
  train::load_state(r, ac_.actor, "the actor");
  train::load_state(r, ac_.critic, "the critic");
  train::load_state(r, ac_.obs_rms, "the observation normaliser");
  train::load_state(r, adam_actor_, "the actor's optimiser");
  train::load_state(r, adam_critic_, "the critic's optimiser");
  r.get_into(std::span<Pcg32>(env_rng_), "the envs' sampling streams");
  rng_ = r.get<Pcg32>();
  r.get_into(std::span<double>(ep_ret_), "the episode returns");
  r.get_into(std::span<int64_t>(ep_len_), "the episode lengths");
  w_now_ = r.get<double>();
  train_ret_sum_ = r.get<double>();
  intrinsic_sum_ = r.get<double>();
  train_eps_ = r.get<int64_t>();
  intrinsic_rows_ = r.get<int64_t>();
  times_ = r.get<TimeShares>();
  r.get_vec(history_);
  if (r.get<uint64_t>() != modules_.size()) r.fail("it has other intrinsic modules");
  for (auto& m : modules_) {
    if (r.get_string() != m->name()) r.fail("it has other intrinsic modules");
    m->load_state(r);
  }
  if ((r.get<uint8_t>() != 0) != (ratings_ != nullptr)) r.fail("its run used the LLM otherwise");
  if (ratings_) ratings_->load_state(r);
  require<Snapshots>(env_, "a resume file").load_state(r);
  if (!r.at_end()) r.fail("it has bytes past the end");
  resumed_ = true;
  if (hot_) {
    // The columns seen so far: those the normaliser has a mean for, and any whose weight rows
    // Adam has moved (a superset is exact: Adam leaves zero rows as they are).
    active_.clear();
    std::fill(seen_.begin(), seen_.end(), 0);
    std::vector<int32_t> cols;
    auto moved = [&](const Mlp& net, const Adam& a, int j) {
      const size_t h = static_cast<size_t>(net.sizes()[1]), lo = static_cast<size_t>(j) * h;
      for (size_t k = lo; k < lo + h; ++k)
        if (a.m()[k] != 0.0f || a.v()[k] != 0.0f) return true;
      return false;
    };
    for (int j = 0; j < d_; ++j)
      if (ac_.obs_rms.mean()[static_cast<size_t>(j)] != 0.0 || moved(ac_.actor, adam_actor_, j) ||
          moved(ac_.critic, adam_critic_, j))
        cols.push_back(j);
    mark_active(cols);
  }
}

}  // namespace ige::train
