#include "systems/llm/rating_service.hpp"

#include <cstdio>
#include <unordered_set>

#include "engine/error.hpp"

namespace ige::llm {

RatingService::RatingService(const TaskInfo& task, PromptStyle style, std::unique_ptr<Rater> rater,
                             const std::string& dictionary_path)
    : task_(task), style_(style), actions_(task.action_names), rater_(std::move(rater)) {
  system_ = system_prompt(task_, style_);
  char ctx[17];
  std::snprintf(ctx, sizeof ctx, "%016llx", static_cast<unsigned long long>(fnv1a64(system_)));
  key_ = DictKey{task_.scene + "/" + task_.variant, ctx, prompt_version(style_)};
  if (!dictionary_path.empty()) {
    dict_ = std::make_unique<Dictionary>(dictionary_path, /*read_only=*/!rater_);
    if (rater_) dict_->add_context(key_, system_);
    dict_->load(key_, actions_, [&](uint64_t k, const std::vector<float>& r) {
      slot_[k] = static_cast<uint32_t>(slot_.size());
      ratings_.insert(ratings_.end(), r.begin(), r.end());
    });
  }
}

void RatingService::lookup(const VecEnv& env, std::span<const uint64_t> keys, Executor& exec,
                           std::span<float> out, std::span<uint8_t> found) {
  const int n = static_cast<int>(keys.size());
  const size_t a = actions_.size();
  // Concurrent look-ups: the cache is only read here.
  exec.parallel_for(n, 256, [&](int b, int e) {
    for (int i = b; i < e; ++i) {
      auto it = slot_.find(keys[static_cast<size_t>(i)]);
      found[static_cast<size_t>(i)] = it != slot_.end();
      if (it != slot_.end())
        std::copy_n(ratings_.begin() + static_cast<ptrdiff_t>(it->second * a), a,
                    out.begin() + static_cast<ptrdiff_t>(static_cast<size_t>(i) * a));
    }
  });
  miss_keys_.clear();
  miss_env_.clear();
  int64_t hits = 0;
  for (int i = 0; i < n; ++i) {
    if (found[static_cast<size_t>(i)]) {
      ++hits;
      continue;
    }
    uint64_t k = keys[static_cast<size_t>(i)];
    bool dup = false;
    for (uint64_t m : miss_keys_) dup = dup || m == k;  // misses per step are few
    if (!dup) {
      miss_keys_.push_back(k);
      miss_env_.push_back(i);
    }
  }
  counters_.hits += hits;
  if (!miss_keys_.empty() && (rater_ || comm_)) {
    std::vector<std::string> texts =
        require<StateTexts>(env, "the LLM rating service").state_texts(miss_env_);
    if (comm_)
      rate_shared(miss_keys_, texts);
    else
      rate_states(miss_keys_, texts);
    for (int i = 0; i < n; ++i) {
      if (found[static_cast<size_t>(i)]) continue;
      auto it = slot_.find(keys[static_cast<size_t>(i)]);
      if (it == slot_.end()) continue;
      found[static_cast<size_t>(i)] = 1;
      std::copy_n(ratings_.begin() + static_cast<ptrdiff_t>(it->second * a), a,
                  out.begin() + static_cast<ptrdiff_t>(static_cast<size_t>(i) * a));
    }
  }
  for (int i = 0; i < n; ++i) counters_.misses += found[static_cast<size_t>(i)] ? 0 : 1;
}

bool RatingService::ratings_of(uint64_t key, std::span<float> out) const {
  auto it = slot_.find(key);
  if (it == slot_.end()) return false;
  const size_t a = actions_.size();
  IGE_ASSERT(out.size() >= a, "room for every action's rating");
  std::copy_n(ratings_.begin() + static_cast<ptrdiff_t>(it->second * a), a, out.begin());
  return true;
}

int64_t RatingService::rate_states(const std::vector<uint64_t>& keys,
                                   const std::vector<std::string>& texts) {
  if (!rater_) return 0;
  const bool remote = rater_->backend() != "rules";
  std::vector<RateRequest> req;
  std::vector<size_t> which;
  std::vector<float> found;
  for (size_t j = 0; j < keys.size(); ++j) {
    if (slot_.count(keys[j])) continue;
    if (auto it = later_.find(keys[j]); it != later_.end()) {
      // Rated by this run before it was resumed: served as the rater's answer was then.
      slot_[keys[j]] = static_cast<uint32_t>(slot_.size());
      ratings_.insert(ratings_.end(), it->second.begin(), it->second.end());
      counters_.queries += 1;
      counters_.requests += 1;
      later_.erase(it);
      continue;
    }
    // A remote rating costs time and money: a run sharing the file may have stored this state
    // since this one loaded it, so read the file again before asking.
    if (remote && dict_ && dict_->find(key_, actions_, keys[j], found)) {
      slot_[keys[j]] = static_cast<uint32_t>(slot_.size());
      ratings_.insert(ratings_.end(), found.begin(), found.end());
      counters_.shared_hits += 1;
      continue;
    }
    req.push_back(RateRequest{system_, state_prompt(task_, texts[j], style_)});
    which.push_back(j);
  }
  if (req.empty()) return 0;
  std::vector<RateReply> rep(req.size());
  // A remote rater's ratings are committed one by one as they arrive (so a kill loses only the
  // replies in flight); the in-process rules rater answers at once, so its batch is one commit.
  ReplyCallback commit_one;
  if (remote && dict_)
    commit_one = [&](size_t j, const RateReply& r) {
      if (r.ok)
        dict_->insert(key_, actions_, {DictEntry{keys[which[j]], texts[which[j]], r.ratings}},
                      rater_->backend(), rater_->model());
    };
  rater_->rate(req, actions_, rep, commit_one);
  std::vector<DictEntry> good;
  for (size_t j = 0; j < rep.size(); ++j) {
    counters_.queries += 1;
    counters_.requests += rep[j].attempts;
    if (!rep[j].ok) {
      counters_.failures += 1;
      last_error_ = rep[j].error;
      continue;
    }
    good.push_back(DictEntry{keys[which[j]], texts[which[j]], rep[j].ratings});
  }
  if (good.empty() && !rep.empty())
    throw RuntimeFailure("the " + rater_->backend() + " rater gave no valid rating for " +
                         std::to_string(rep.size()) + " state(s); last error: " + last_error_);
  if (!remote && dict_) dict_->insert(key_, actions_, good, rater_->backend(), rater_->model());
  // Committed before served: what the run used is what the file holds.
  for (auto& e : good) {
    slot_[e.state_key] = static_cast<uint32_t>(slot_.size());
    ratings_.insert(ratings_.end(), e.ratings.begin(), e.ratings.end());
  }
  return static_cast<int64_t>(good.size());
}

void RatingService::share_over(Comm& comm) {
  if (comm.size() == 1) return;
  if (!comm.root() && (rater_ || dict_))
    throw UsageError(
        "share_over: the root rank rates and keeps the dictionary, the others "
        "neither");
  comm_ = &comm;
  ByteWriter w;
  std::vector<uint64_t> keys(slot_.size());
  for (const auto& [k, slot] : slot_) keys[slot] = k;
  w.put_vec(keys);
  w.put_vec(ratings_);
  w.put(counters_);
  std::string bytes = w.data();
  Comm::Kind kind(comm, "ratings");
  comm.bcast(bytes);
  if (comm.root()) return;
  ByteReader r(bytes, "the root rank's dictionary");
  r.get_vec(keys);
  r.get_vec(ratings_);
  counters_ = r.get<RatingCounters>();
  slot_.clear();
  for (uint64_t k : keys) slot_[k] = static_cast<uint32_t>(slot_.size());
}

void RatingService::rate_shared(const std::vector<uint64_t>& keys,
                                const std::vector<std::string>& texts) {
  const size_t before = slot_.size();
  ByteWriter w;
  if (comm_->root()) {
    std::string error;
    try {
      rate_states(keys, texts);
    } catch (const std::exception& e) {
      error = e.what();
    }
    // rate_states adds only keys it was asked for: find their new slots among those.
    std::vector<uint64_t> added(slot_.size() - before);
    for (uint64_t k : keys)
      if (auto it = slot_.find(k); it != slot_.end() && it->second >= before)
        added[it->second - before] = k;
    w.put_string(error);
    w.put_vec(added);
    w.put_vec(std::vector<float>(
        ratings_.begin() + static_cast<ptrdiff_t>(before * actions_.size()), ratings_.end()));
    w.put(counters_);
    w.put_string(last_error_);
  }
  std::string bytes = w.data();
  Comm::Kind kind(*comm_, "ratings");
  comm_->bcast(bytes);
  ByteReader r(bytes, "the root rank's ratings");
  const std::string error = r.get_string();
  if (!comm_->root()) {
    std::vector<uint64_t> added;
    std::vector<float> rows;
    r.get_vec(added);
    r.get_vec(rows);
    for (uint64_t k : added) slot_[k] = static_cast<uint32_t>(slot_.size());
    ratings_.insert(ratings_.end(), rows.begin(), rows.end());
    counters_ = r.get<RatingCounters>();
    last_error_ = r.get_string();
  }
  if (!error.empty()) throw RuntimeFailure(error);
}

void RatingService::save_state(ByteWriter& w) const {
  std::vector<uint64_t> keys(slot_.size());
  for (const auto& [k, slot] : slot_) keys[slot] = k;
  w.put_vec(keys);
  w.put(counters_);
}

void RatingService::load_state(ByteReader& r) {
  std::vector<uint64_t> keys;
  r.get_vec(keys);
  const auto counters = r.get<RatingCounters>();
  const size_t a = actions_.size();
  std::unordered_map<uint64_t, uint32_t> slot;
  std::vector<float> ratings;
  ratings.reserve(keys.size() * a);
  for (uint64_t k : keys) {
    auto it = slot_.find(k);
    if (it == slot_.end())
      throw UsageError("--resume: the dictionary lacks " +
                       std::to_string(keys.size() - slot.size()) +
                       " rated state(s) the checkpoint had; resume with the run's own dictionary");
    slot[k] = static_cast<uint32_t>(slot.size());
    ratings.insert(ratings.end(), ratings_.begin() + static_cast<ptrdiff_t>(it->second * a),
                   ratings_.begin() + static_cast<ptrdiff_t>((it->second + 1) * a));
  }
  later_.clear();
  for (const auto& [k, s] : slot_)
    if (!slot.count(k))
      later_[k].assign(ratings_.begin() + static_cast<ptrdiff_t>(s * a),
                       ratings_.begin() + static_cast<ptrdiff_t>((s + 1) * a));
  slot_ = std::move(slot);
  ratings_ = std::move(ratings);
  counters_ = counters;
}

}  // namespace ige::llm
