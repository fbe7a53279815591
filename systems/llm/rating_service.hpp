#pragma once
/// The LLM look-up every env instance goes through: an in-memory cache of D in front of the
/// SQLite dictionary and a rater. Per step: all envs look up concurrently (read-only cache);
/// the misses are de-duplicated by state key (first env first, so the order is fixed), their
/// phi(s) prompts are sent to the rater together (the HTTP backend runs them in parallel), and
/// only validated ratings are committed to the dictionary (one transaction) and the cache.
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "engine/comm.hpp"
#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "systems/llm/dictionary.hpp"
#include "systems/llm/prompt.hpp"
#include "systems/llm/rater.hpp"

namespace ige::llm {

struct RatingCounters {
  int64_t queries = 0;   ///< prompts answered by the rater (a retry is not a new query)
  int64_t hits = 0;      ///< env look-ups answered from D
  int64_t misses = 0;    ///< env look-ups with no rating (replay miss or a failed reply)
  int64_t failures = 0;  ///< prompts whose replies stayed invalid after every retry
  int64_t requests = 0;  ///< HTTP requests or rule answers, retries included
  /// States a remote rater was not asked for because the file had them when asked (stored by
  /// another run sharing it since this one loaded it)
  int64_t shared_hits = 0;
};

class RatingService {
 public:
  /// `rater` null means replay: D alone, a miss is counted, never invented. `dictionary_path`
  /// empty keeps D in memory only.
  RatingService(const TaskInfo& task, PromptStyle style, std::unique_ptr<Rater> rater,
                const std::string& dictionary_path);

  int num_actions() const { return static_cast<int>(actions_.size()); }
  /// For each env i: out[i * A + a] = D(s_i, a) and found[i] = 1, or found[i] = 0 on a miss.
  /// `keys` are the env's StateKeys; misses read its StateTexts (a UsageError when the env has
  /// none and a rater or the root must be asked).
  void lookup(const VecEnv& env, std::span<const uint64_t> keys, Executor& exec,
              std::span<float> out, std::span<uint8_t> found);

  const RatingCounters& counters() const { return counters_; }
  int64_t size() const { return static_cast<int64_t>(slot_.size()); }  ///< states in D
  const DictKey& key() const { return key_; }
  std::string backend() const { return rater_ ? rater_->backend() : "replay"; }
  /// The last failure message of the rater (empty when none).
  const std::string& last_error() const { return last_error_; }

  /// A run split over MPI ranks: the root (made with the rater and the dictionary) answers for
  /// every rank, the others (made with neither) keep a copy of its cache. Called on every rank
  /// after construction (a collective: the root's cache and counters reach the others); from
  /// then on lookup is a collective too, with env a DistributedVecEnv: the misses' phi(s) texts
  /// are gathered from the ranks that hold them, the root rates each state once, and its new
  /// ratings and counters reach every rank, so every rank's look-ups give the same answers.
  void share_over(Comm& comm);

  /// Rates the given states (phi(s) texts) now; for prefill. Returns how many were new.
  int64_t rate_states(const std::vector<uint64_t>& keys, const std::vector<std::string>& texts);
  bool has(uint64_t key) const { return slot_.count(key) != 0; }
  /// The ratings of state `key` (num_actions() of them) into `out`; false when it has none.
  bool ratings_of(uint64_t key, std::span<float> out) const;

  /// For resumable training: the states in the cache (in the order they came) and the counters.
  void save_state(ByteWriter& w) const;
  /// Puts the cache and the counters back where save_state found them. Ratings the dictionary
  /// gained after that (the killed run went on) are not asked again: each serves the look-up
  /// that first meets its state and counts as the query the unbroken run made there. Throws
  /// UsageError when the dictionary lacks a state the cache had.
  void load_state(ByteReader& r);

 private:
  TaskInfo task_;
  PromptStyle style_;
  std::vector<std::string> actions_;
  std::string system_;
  DictKey key_;
  std::unique_ptr<Rater> rater_;
  std::unique_ptr<Dictionary> dict_;
  Comm* comm_ = nullptr;  // share_over's, when split over ranks
  /// The root's rate_states for every rank (share_over): the new cache rows and the counters.
  void rate_shared(const std::vector<uint64_t>& keys, const std::vector<std::string>& texts);
  std::unordered_map<uint64_t, uint32_t> slot_;  // state key -> row of ratings_
  std::vector<float> ratings_;
  RatingCounters counters_;
  // After load_state: ratings in the dictionary that the saved run had not met yet.
  std::unordered_map<uint64_t, std::vector<float>> later_;
  std::string last_error_;
  // Per-step scratch, kept to avoid allocating in the step loop.
  std::vector<uint64_t> miss_keys_;
  std::vector<int> miss_env_;
};

}  // namespace ige::llm
