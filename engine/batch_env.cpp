#include "engine/batch_env.hpp"

#include <algorithm>
#include <cstring>

#include "engine/error.hpp"
#include "engine/hash.hpp"

namespace ige {

BatchEnv::BatchEnv(int num_envs, Executor& exec, int max_episode_steps)
    : world_(num_envs), exec_(exec), max_episode_steps_(max_episode_steps) {
  episode_table_ = world_.create_table<Pcg32, EpisodeClock, Action>("episode", 1);
}

void BatchEnv::finalize(Space obs_space, Space act_space, TaskInfo task) {
  spec_.observation = std::move(obs_space);
  spec_.action = std::move(act_space);
  spec_.task = std::move(task);
  TaskInfo& info = spec_.task;
  if (max_episode_steps_ > 0)
    info.max_episode_steps = info.max_episode_steps > 0
                                 ? std::min(info.max_episode_steps, max_episode_steps_)
                                 : max_episode_steps_;
  obs_dim_ = spec_.observation.flat_size();
  size_t n = static_cast<size_t>(num_envs());
  replay_ = replays_episodes();
  offer<SplitBatch>(this);
  offer<Snapshots>(replay_ || state_outside_world().empty() ? this : nullptr);
  if (replay_) {
    IGE_ASSERT(info.max_episode_steps > 0, "a scene that replays episodes needs a time limit");
    episode_start_.assign(n, {});
    episode_actions_.assign(n, {});
    for (auto& a : episode_actions_) a.reserve(static_cast<size_t>(info.max_episode_steps));
  }
  obs_.assign(n * obs_dim_, 0.0f);
  final_obs_.assign(n * obs_dim_, 0.0f);
  reward_.assign(n, 0.0f);
  terminated_.assign(n, 0);
  truncated_.assign(n, 0);

  // The engine's two systems cost about a nanosecond per env, so any chunk is worth a task for
  // them: their grain is "no limit", and a fused pass, which takes the smallest grain of its
  // systems, takes the scene's (run staged, they run on one thread).
  constexpr int kEngineGrain = 1 << 30;
  auto add = [this](SystemDesc s) {
    s.grain = kEngineGrain;
    schedule_.add(std::move(s));
  };
  // Time limit: counts the step and truncates an episode that reaches the limit unterminated.
  add(SystemDesc{
      .name = "time_limit",
      .reads = ids<DoneBuffer>(),
      .writes = ids<EpisodeClock, TruncatedBuffer>(),
      .fn =
          [this](int b, int e) {
            // Raw restrict pointers: the loop vectorises (it runs once per env per step).
            int32_t* __restrict steps = &world_.column<EpisodeClock>(episode_table_).data()->steps;
            uint8_t* __restrict trunc = truncated_buffer().data();
            const uint8_t* __restrict term = terminated().data();
            const int limit = max_episode_steps_;
            if (limit <= 0) {
              for (int i = b; i < e; ++i) {
                ++steps[i];
                trunc[i] = 0;
              }
              return;
            }
            for (int i = b; i < e; ++i) {
              int s = ++steps[i];
              trunc[i] = static_cast<uint8_t>((s >= limit) & (term[i] == 0));
            }
          },
  });
  // Auto-reset: keeps the last observation of a finished episode, then starts a new one. It is
  // exclusive: the scene's reset_env rewrites every component of the env, which no list names
  // (the lists below only say what the engine's own part touches).
  add(SystemDesc{
      .name = "auto_reset",
      .reads = ids<DoneBuffer, TruncatedBuffer>(),
      .writes = ids<ObservationBuffer, EpisodeClock, Pcg32>(),
      .fn =
          [this](int b, int e) {
            const uint8_t* __restrict term = terminated_.data();
            const uint8_t* __restrict trunc = truncated_.data();
            // Most envs are not done: test 8 flags at a time and skip the quiet groups.
            int i = b;
            for (; i + 8 <= e; i += 8) {
              uint64_t t, u;
              std::memcpy(&t, term + i, 8);
              std::memcpy(&u, trunc + i, 8);
              if ((t | u) == 0) continue;
              for (int k = i; k < i + 8; ++k)
                if (term[k] | trunc[k]) finish_episode(k);
            }
            for (; i < e; ++i)
              if (term[i] | trunc[i]) finish_episode(i);
          },
      .exclusive = true,
  });
}

void BatchEnv::finish_episode(int i) {
  size_t u = static_cast<size_t>(i);
  std::memcpy(&final_obs_[u * obs_dim_], &obs_[u * obs_dim_], obs_dim_ * sizeof(float));
  restart_env(i);
}

void BatchEnv::restart_env(int i) {
  const size_t u = static_cast<size_t>(i);
  world_.column<EpisodeClock>(episode_table_)[u].steps = 0;
  if (replay_) {
    world_.save_env(i, episode_start_[u]);
    episode_actions_[u].clear();
  }
  reset_env(i, world_.column<Pcg32>(episode_table_)[u]);
}

void BatchEnv::start_env(int i, Pcg32 rng) {
  world_.column<Pcg32>(episode_table_)[static_cast<size_t>(i)] = rng;
  restart_env(i);
}

void BatchEnv::clear_outputs() {
  std::fill(reward_.begin(), reward_.end(), 0.0f);
  std::fill(terminated_.begin(), terminated_.end(), uint8_t{0});
  std::fill(truncated_.begin(), truncated_.end(), uint8_t{0});
  std::fill(final_obs_.begin(), final_obs_.end(), 0.0f);
}

void BatchEnv::reset(uint64_t seed) {
  IGE_ASSERT(obs_dim_ > 0, "a scene must call finalize() in its constructor");
  for (int i = 0; i < num_envs(); ++i) start_env(i, Pcg32::from(seed, global_env(i)));
  clear_outputs();
}

void BatchEnv::reset_each(std::span<const uint64_t> seeds) {
  IGE_ASSERT(obs_dim_ > 0, "a scene must call finalize() in its constructor");
  if (seeds.size() != static_cast<size_t>(num_envs()))
    throw UsageError("reset_each: " + std::to_string(seeds.size()) + " seeds for " +
                     std::to_string(num_envs()) + " envs; give one seed per env");
  for (int i = 0; i < num_envs(); ++i) start_env(i, Pcg32::from(seeds[static_cast<size_t>(i)], 0));
  clear_outputs();
}

void BatchEnv::reset_next(int env) {
  if (env < 0 || env >= num_envs())
    throw UsageError("reset_next: env " + std::to_string(env) + " out of range [0, " +
                     std::to_string(num_envs()) + ")");
  const size_t u = static_cast<size_t>(env);
  restart_env(env);
  reward_[u] = 0.0f;
  terminated_[u] = truncated_[u] = 0;
}

void BatchEnv::step(std::span<const int32_t> actions) {
  IGE_ASSERT(actions.size() == static_cast<size_t>(num_envs()), "one action per env instance");
  Action* __restrict act = world_.column<Action>(episode_table_).data();
  for (size_t i = 0; i < actions.size(); ++i) act[i].value = actions[i];
  if (replay_)  // before the step: an episode it ends starts a fresh log in the auto-reset
    for (size_t i = 0; i < actions.size(); ++i) episode_actions_[i].push_back(actions[i]);
  schedule_.run(exec_, num_envs());
}

uint64_t BatchEnv::state_hash() const {
  StateHasher h;
  h.add(world_.state_hash());
  h.add_bytes(obs_.data(), obs_.size() * sizeof(float));
  h.add_bytes(reward_.data(), reward_.size() * sizeof(float));
  h.add_bytes(terminated_.data(), terminated_.size());
  h.add_bytes(truncated_.data(), truncated_.size());
  return h.digest();
}

void BatchEnv::save_state(ByteWriter& w) const {
  if (!capability<Snapshots>()) throw UsageError(state_outside_world());
  w.put_string(task().scene);
  w.put<uint64_t>(static_cast<uint64_t>(num_envs()));
  world_.save(w);
  w.put_vec(obs_);
  w.put_vec(final_obs_);
  w.put_vec(reward_);
  w.put_vec(terminated_);
  w.put_vec(truncated_);
  if (replay_)
    for (int i = 0; i < num_envs(); ++i) {
      w.put_string(episode_start_[static_cast<size_t>(i)]);
      w.put_vec(episode_actions_[static_cast<size_t>(i)]);
    }
  save_scene_state(w);
}

void BatchEnv::replay_env(int i, const std::string& start, const std::vector<int32_t>& log) {
  const size_t u = static_cast<size_t>(i);
  world_.load_env(i, start);
  restart_env(i);  // reset_env rebuilds what lives outside the World
  for (int32_t a : log) {
    world_.column<Action>(episode_table_)[u].value = a;
    schedule_.run_envs(i, i + 1);
  }
  episode_actions_[u] = log;
}

void BatchEnv::load_state(ByteReader& r) {
  if (!capability<Snapshots>()) throw UsageError(state_outside_world());
  if (r.get_string() != task().scene) r.fail("it holds another scene's state");
  if (r.get<uint64_t>() != static_cast<uint64_t>(num_envs()))
    r.fail("it holds another number of envs");
  world_.load(r);
  std::vector<float> obs(obs_.size()), final_obs(final_obs_.size()), reward(reward_.size());
  std::vector<uint8_t> term(terminated_.size()), trunc(truncated_.size());
  r.get_into(std::span<float>(obs), "observations");
  r.get_into(std::span<float>(final_obs), "final observations");
  r.get_into(std::span<float>(reward), "rewards");
  r.get_into(std::span<uint8_t>(term), "terminated flags");
  r.get_into(std::span<uint8_t>(trunc), "truncated flags");
  if (replay_) {
    const size_t n = static_cast<size_t>(num_envs());
    std::vector<uint64_t> saved(n);
    for (size_t i = 0; i < n; ++i) saved[i] = world_.env_hash(static_cast<int>(i));
    std::vector<std::string> start(n);
    std::vector<std::vector<int32_t>> log(n);
    for (size_t i = 0; i < n; ++i) {
      start[i] = r.get_string();
      r.get_vec(log[i]);
      std::string rows;
      world_.save_env(static_cast<int>(i), rows);
      if (start[i].size() != rows.size()) r.fail("an env's rows are of another layout");
      if (log[i].size() > static_cast<size_t>(task().max_episode_steps))
        r.fail("an episode's actions run past the time limit");
    }
    // Each env's episode replayed on its own (envs are independent), side by side; the schedule
    // is built first (run_envs would build it lazily, from every thread at once).
    schedule_.build();
    std::vector<uint8_t> diverged(n, 0);
    exec_.parallel_for(
        static_cast<int>(n), 1,
        [&](int b, int e) {
          for (int i = b; i < e; ++i) {
            const size_t u = static_cast<size_t>(i);
            replay_env(i, start[u], log[u]);
            diverged[u] = world_.env_hash(i) != saved[u];
          }
        },
        /*balance=*/true);
    for (size_t i = 0; i < n; ++i)
      if (diverged[i])
        r.fail("replaying env " + std::to_string(i) + "'s episode (" +
               std::to_string(log[i].size()) +
               " steps) did not end in the saved state (a file of another build or machine?)");
  }
  obs_ = std::move(obs);
  final_obs_ = std::move(final_obs);
  reward_ = std::move(reward);
  terminated_ = std::move(term);
  truncated_ = std::move(trunc);
  load_scene_state(r);
}

double BatchEnv::bytes_per_env() const {
  double buffers = static_cast<double>((2 * obs_dim_ + 1) * sizeof(float) + 2);
  return world_.bytes_per_env() + buffers;
}

}  // namespace ige
