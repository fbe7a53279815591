#include "engine/distributed_env.hpp"

#include <algorithm>
#include <cstring>
#include <limits>

#include "engine/error.hpp"
#include "engine/hash.hpp"

namespace ige {

DistributedVecEnv::DistributedVecEnv(std::unique_ptr<VecEnv> local, int total, Comm& comm)
    : local_(std::move(local)),
      total_(total),
      first_(comm.first(comm.rank(), total)),
      comm_(comm),
      d_(local_->obs_dim()) {
  const int mine = comm.first(comm.rank() + 1, total) - first_;
  if (local_->num_envs() != mine)
    throw UsageError("distributed env: rank " + std::to_string(comm.rank()) + " holds " +
                     std::to_string(local_->num_envs()) + " envs, its share of " +
                     std::to_string(total) + " is " + std::to_string(mine));
  if (mine < 1)
    throw UsageError(std::to_string(total) + " envs cannot be split over " +
                     std::to_string(comm.size()) + " MPI ranks: give at least one env per rank");
  require<SplitBatch>(*local_, "a batch split over MPI ranks").set_first_env(first_);
  // The same scene on every rank: each forwards what its local env offers.
  if (local_->capability<StateKeys>()) offer<StateKeys>(this);
  if (local_->capability<StateTexts>()) offer<StateTexts>(this);
  if (local_->capability<NamedActions>()) offer<NamedActions>(this);
  if (local_->capability<OneHotObservations>()) offer<OneHotObservations>(this);
  if (local_->capability<Snapshots>()) offer<Snapshots>(this);
  for (int r = 0; r < comm.size(); ++r) {
    count_.push_back(static_cast<size_t>(comm.first(r + 1, total) - comm.first(r, total)));
  }
  const size_t n = static_cast<size_t>(total);
  obs_.assign(n * d_, 0.0f), final_obs_.assign(n * d_, 0.0f), reward_.assign(n, 0.0f);
  term_.assign(n, 0), trunc_.assign(n, 0), success_.assign(n, 0);
  ret_.assign(static_cast<size_t>(mine), 0.0);
  local_success_.assign(static_cast<size_t>(mine), 0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  local_progress_.assign(static_cast<size_t>(mine), nan);
  progress_.assign(n, nan);
  local_keys_.resize(static_cast<size_t>(mine));
}

// One gather per step: each rank packs its envs' rows (observation, final observation, reward,
// the three flags) into one block, and the blocks land rank by rank.
void DistributedVecEnv::gather() {
  Comm::Kind kind(comm_, "env");
  const size_t per = row_bytes();
  const size_t mine = ret_.size();
  send_.resize(mine * per);
  auto obs = local_->observations(), fin = local_->final_observations();
  auto rew = local_->rewards();
  auto te = local_->terminated(), tr = local_->truncated();
  for (size_t j = 0; j < mine; ++j) {
    char* p = send_.data() + j * per;
    std::memcpy(p, obs.data() + j * d_, d_ * sizeof(float));
    std::memcpy(p + d_ * sizeof(float), fin.data() + j * d_, d_ * sizeof(float));
    std::memcpy(p + 2 * d_ * sizeof(float), &rew[j], sizeof(float));
    std::memcpy(p + 2 * d_ * sizeof(float) + sizeof(float), &local_progress_[j], sizeof(double));
    const size_t flags = 2 * d_ * sizeof(float) + sizeof(float) + sizeof(double);
    p[flags] = static_cast<char>(te[j]);
    p[flags + 1] = static_cast<char>(tr[j]);
    p[flags + 2] = static_cast<char>(local_success_[j]);
  }
  recv_.resize(static_cast<size_t>(total_) * per);
  std::vector<size_t> bytes(count_.size());
  for (size_t r = 0; r < bytes.size(); ++r) bytes[r] = count_[r] * per;
  comm_.allgather_bytes(send_.data(), send_.size(), recv_.data(), bytes);
  for (size_t i = 0; i < static_cast<size_t>(total_); ++i) {
    const char* p = recv_.data() + i * per;
    std::memcpy(obs_.data() + i * d_, p, d_ * sizeof(float));
    std::memcpy(final_obs_.data() + i * d_, p + d_ * sizeof(float), d_ * sizeof(float));
    std::memcpy(&reward_[i], p + 2 * d_ * sizeof(float), sizeof(float));
    std::memcpy(&progress_[i], p + 2 * d_ * sizeof(float) + sizeof(float), sizeof(double));
    const size_t flags = 2 * d_ * sizeof(float) + sizeof(float) + sizeof(double);
    term_[i] = static_cast<uint8_t>(p[flags]);
    trunc_[i] = static_cast<uint8_t>(p[flags + 1]);
    success_[i] = static_cast<uint8_t>(p[flags + 2]);
  }
}

void DistributedVecEnv::reset(uint64_t seed) {
  local_->reset(seed);
  std::fill(ret_.begin(), ret_.end(), 0.0);
  std::fill(local_success_.begin(), local_success_.end(), uint8_t{0});
  std::fill(local_progress_.begin(), local_progress_.end(),
            std::numeric_limits<double>::quiet_NaN());
  gather();
}

void DistributedVecEnv::reset_each(std::span<const uint64_t> seeds) {
  if (seeds.size() != static_cast<size_t>(total_))
    throw UsageError("reset_each: " + std::to_string(seeds.size()) + " seeds for " +
                     std::to_string(total_) + " envs; give one seed per env");
  local_->reset_each(seeds.subspan(static_cast<size_t>(first_), ret_.size()));
  std::fill(ret_.begin(), ret_.end(), 0.0);
  std::fill(local_success_.begin(), local_success_.end(), uint8_t{0});
  std::fill(local_progress_.begin(), local_progress_.end(),
            std::numeric_limits<double>::quiet_NaN());
  gather();
}

void DistributedVecEnv::reset_next(int env) {
  if (env < 0 || env >= total_)
    throw UsageError("reset_next: env " + std::to_string(env) + " out of range [0, " +
                     std::to_string(total_) + ")");
  const int owner = owner_of(env);
  const size_t u = static_cast<size_t>(env);
  if (mine(env)) {
    const int j = env - first_;
    local_->reset_next(j);
    ret_[static_cast<size_t>(j)] = 0;
    local_success_[static_cast<size_t>(j)] = 0;
    local_progress_[static_cast<size_t>(j)] = std::numeric_limits<double>::quiet_NaN();
    std::copy_n(
        local_->observations().begin() + static_cast<ptrdiff_t>(static_cast<size_t>(j) * d_), d_,
        obs_.begin() + static_cast<ptrdiff_t>(u * d_));
  }
  Comm::Kind kind(comm_, "env");
  comm_.bcast_bytes(obs_.data() + u * d_, d_ * sizeof(float), owner);
  reward_[u] = 0.0f;
  term_[u] = trunc_[u] = success_[u] = 0;
  progress_[u] = std::numeric_limits<double>::quiet_NaN();
}

void DistributedVecEnv::step(std::span<const int32_t> actions) {
  if (actions.size() != static_cast<size_t>(total_))
    throw UsageError("step: " + std::to_string(actions.size()) + " actions for " +
                     std::to_string(total_) + " envs");
  local_->step(actions.subspan(static_cast<size_t>(first_), ret_.size()));
  auto rew = local_->rewards();
  auto te = local_->terminated(), tr = local_->truncated();
  for (size_t j = 0; j < ret_.size(); ++j) {
    ret_[j] += rew[j];
    local_success_[j] = 0;
    local_progress_[j] = std::numeric_limits<double>::quiet_NaN();
    if (te[j] | tr[j]) {
      local_success_[j] = local_->is_success(static_cast<int>(j), ret_[j]) ? 1 : 0;
      local_progress_[j] = local_->progress(static_cast<int>(j));
      ret_[j] = 0;
    }
  }
  gather();
}

bool DistributedVecEnv::is_success(int env, double) const {
  return success_.at(static_cast<size_t>(env)) != 0;
}

double DistributedVecEnv::progress(int env) const {
  return progress_.at(static_cast<size_t>(env));
}

void DistributedVecEnv::state_keys(std::span<uint64_t> out) const {
  local_->capability<StateKeys>()->state_keys(local_keys_);
  Comm::Kind kind(comm_, "env");
  comm_.allgather<uint64_t>(local_keys_, out, count_);
}

void DistributedVecEnv::named_actions(std::span<int32_t> out) const {
  const size_t a = task().action_names.size();
  local_named_.resize(static_cast<size_t>(local_->num_envs()) * a);
  local_->capability<NamedActions>()->named_actions(local_named_);
  if (named_count_.empty())
    for (size_t c : count_) named_count_.push_back(c * a);
  Comm::Kind kind(comm_, "env");
  comm_.allgather<int32_t>(local_named_, out, named_count_);
}

void DistributedVecEnv::one_hot_columns(std::span<int32_t> out) const {
  local_hot_.resize(static_cast<size_t>(local_->num_envs()));
  local_->capability<OneHotObservations>()->one_hot_columns(local_hot_);
  if (out.size() != static_cast<size_t>(total_))
    throw UsageError("one_hot_columns: room for " + std::to_string(out.size()) + " columns, " +
                     std::to_string(total_) + " envs");
  Comm::Kind kind(comm_, "env");
  comm_.allgather<int32_t>(local_hot_, out, count_);
}

std::string DistributedVecEnv::state_text(int env) const {
  if (!mine(env))
    throw UsageError("state_text: env " + std::to_string(env) + " is held by another MPI rank; " +
                     "use state_texts");
  return local_->capability<StateTexts>()->state_text(env - first_);
}

int DistributedVecEnv::owner_of(int env) const {
  int owner = 0;
  while (comm_.first(owner + 1, total_) <= env) ++owner;
  return owner;
}

std::vector<std::string> DistributedVecEnv::state_texts(std::span<const int> envs) const {
  std::vector<std::string> own;
  for (int i : envs)
    if (mine(i)) own.push_back(local_->capability<StateTexts>()->state_text(i - first_));
  Comm::Kind kind(comm_, "env");
  std::vector<std::string> all = comm_.allgather_strings(own);
  // Rank r's texts come in the order its envs appear in `envs`, after those of ranks before it.
  std::vector<size_t> next(count_.size() + 1, 0);  // per rank: its next text in `all`
  std::vector<int> owner(envs.size());
  for (size_t k = 0; k < envs.size(); ++k) {
    owner[k] = owner_of(envs[k]);
    ++next[static_cast<size_t>(owner[k]) + 1];
  }
  for (size_t r = 1; r < next.size(); ++r) next[r] += next[r - 1];
  std::vector<std::string> out(envs.size());
  for (size_t k = 0; k < envs.size(); ++k)
    out[k] = std::move(all[next[static_cast<size_t>(owner[k])]++]);
  return out;
}

uint64_t DistributedVecEnv::state_hash() const {
  uint64_t mine_h = local_->state_hash();
  std::vector<uint64_t> all(count_.size());
  std::vector<size_t> one(count_.size(), 1);
  comm_.allgather<uint64_t>(std::span<const uint64_t>(&mine_h, 1), all, one);
  StateHasher h;
  h.add_bytes(all.data(), all.size() * sizeof(uint64_t));
  return h.digest();
}

void DistributedVecEnv::save_state(ByteWriter& w) const {
  w.put<uint64_t>(static_cast<uint64_t>(comm_.size()));
  w.put<uint64_t>(static_cast<uint64_t>(comm_.rank()));
  local_->capability<Snapshots>()->save_state(w);
  w.put_vec(obs_);
  w.put_vec(final_obs_);
  w.put_vec(reward_);
  w.put_vec(term_);
  w.put_vec(trunc_);
  w.put_vec(success_);
  w.put_vec(ret_);
  w.put_vec(local_success_);
}

void DistributedVecEnv::load_state(ByteReader& r) {
  const auto ranks = r.get<uint64_t>();
  if (ranks != static_cast<uint64_t>(comm_.size()))
    r.fail("it holds a run split over " + std::to_string(ranks) + " ranks, not " +
           std::to_string(comm_.size()));
  if (r.get<uint64_t>() != static_cast<uint64_t>(comm_.rank())) r.fail("it is another rank's");
  local_->capability<Snapshots>()->load_state(r);
  r.get_into(std::span<float>(obs_), "observations");
  r.get_into(std::span<float>(final_obs_), "final observations");
  r.get_into(std::span<float>(reward_), "rewards");
  r.get_into(std::span<uint8_t>(term_), "terminated flags");
  r.get_into(std::span<uint8_t>(trunc_), "truncated flags");
  r.get_into(std::span<uint8_t>(success_), "success flags");
  r.get_into(std::span<double>(ret_), "returns");
  r.get_into(std::span<uint8_t>(local_success_), "local success flags");
}

}  // namespace ige
