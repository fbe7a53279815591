#pragma once
/// Rater backends: something that answers rating prompts. `rules` (offline, task knowledge, in
/// the process), `openai` (any OpenAI-compatible chat-completions endpoint over HTTP). Every
/// backend's reply text goes through parse_reply, so only validated ratings come out.
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/vecenv.hpp"
#include "systems/llm/rules.hpp"

namespace ige::llm {

struct RateRequest {
  std::string system;  ///< the system prompt
  std::string user;    ///< the per-state prompt (holds phi(s))
};

struct RateReply {
  bool ok = false;
  std::vector<float> ratings;  ///< validated, one per action (when ok)
  std::string text;            ///< the last raw reply text
  std::string error;           ///< why no valid rating came back (when !ok)
  int attempts = 0;            ///< requests sent for this prompt (1 = no retry)
};

/// Called once per request as soon as its reply is final (from the thread that got it, one call
/// at a time), so a caller can commit each rating the moment it exists.
struct RateReply;
using ReplyCallback = std::function<void(size_t index, const RateReply& reply)>;

class Rater {
 public:
  virtual ~Rater() = default;
  virtual std::string backend() const = 0;  ///< "rules" or "openai"
  virtual std::string model() const = 0;    ///< e.g. "rules-v1", "gpt-4"
  /// Answers every request; out[i] belongs to requests[i]. `actions` are the names every reply
  /// must rate. May work on several requests at once; calls `on_reply` (if set) per reply.
  virtual void rate(std::span<const RateRequest> requests, const std::vector<std::string>& actions,
                    std::span<RateReply> out, const ReplyCallback& on_reply = {}) = 0;
};

/// How the rules rater errs, to model an LLM's inaccuracy. llm-like and flip draw from a stream
/// seeded by (seed, prompt), systematic from (seed, the state's RuleAnswer::key), so a state is
/// always answered the same way and a dictionary stays one consistent opinion, whatever the order
/// of the queries.
struct RuleErrors {
  /// "llm-like": in a share `rate` of states one of the task's plausible wrong actions
  /// (RuleAnswer::plausible_wrong) is rated 1 and the actions rated best take its old rating;
  /// "flip": in a share `rate` of states every rating r becomes 1 - r (a stress test);
  /// "systematic": one misconception over a region of states (systematic_affected): there the
  /// scene's misread action (RuleAnswer::misread) is rated best with a confidence c in
  /// [0.55, 0.95) drawn per (seed, key), every other rating r becoming r (1 - c); elsewhere the
  /// rules' ratings. With chain-of-thought prompts the region is the first half of the plain
  /// prompt's (kCotBandShare): reasoning corrects half the misconception.
  std::string model = "llm-like";
  double rate = 0;
  double jitter = 0;  ///< std of Gaussian noise on every rating, clamped to [0, 1]
};

/// The systematic model's confidence range and the share of its region chain-of-thought keeps.
inline constexpr double kSystematicConfidenceLow = 0.55, kSystematicConfidenceHigh = 0.95;
inline constexpr double kCotBandShare = 0.5;

/// Whether the systematic model misrates the state `a` (the rules' answer with its features):
/// its RuleAnswer::position lies in the band [o, o + rate) (wrapping at 1; with `cot`,
/// [o, o + rate * kCotBandShare)), o drawn once per seed, and the scene names a misread action
/// there. For any state the chance over seeds is `rate` (times kCotBandShare), so `rate` is the
/// expected share of states affected; on DeepSea, whose positions are ranks among the reachable
/// cells, it is the share for every seed (to one state).
bool systematic_affected(const RuleAnswer& a, const RuleErrors& errors, uint64_t seed, bool cot);

/// The offline rater: reads phi(s) and the action names back out of the prompt text and answers
/// from the task's own rules (SceneInfo::rules, the scene's knowledge of good play: an oracle-like
/// upper bound, not a language model) in exactly the reply format an LLM is asked for, with the
/// errors of `errors`. A task without rules gets replies that say so (each a failed rating).
std::unique_ptr<Rater> make_rules_rater(TaskRules rules, const RuleErrors& errors, uint64_t seed);
/// The same with `flip` errors at `flip_rate`.
std::unique_ptr<Rater> make_rules_rater(TaskRules rules, double flip_rate, uint64_t seed);

/// The rules rater's raw reply text for one prompt (what rate() parses); for tests.
std::string rules_reply_text(const RateRequest& request, const TaskRules& rules,
                             const RuleErrors& errors, uint64_t seed);

struct OpenAiOptions {
  std::string base_url;       ///< posts to BASE/chat/completions
  std::string model;          ///< the "model" field
  std::string api_key;        ///< sent as "Authorization: Bearer ..."; never logged or written
  double timeout_s = 30;      ///< per request
  int max_retries = 5;        ///< extra tries after the first, on 429, 5xx, timeouts, bad replies
  int max_in_flight = 8;      ///< requests at once
  double backoff_s = 0.5;     ///< first retry delay, doubled each time (Retry-After wins on 429)
  double max_backoff_s = 20;  ///< cap of one delay
  double temperature = 0.7;   ///< sent with every request; part of model() (provenance)
  /// https: a PEM file of the CA certificates to trust instead of the system's (a local or
  /// private endpoint). The server's certificate and host name are always checked.
  std::string ca_file;
};

/// The HTTP backend (libcurl). Throws UsageError for a missing URL or key, a URL that is neither
/// https:// nor http:// to a loopback address (the key would cross the network in clear text),
/// or an unreadable --llm-ca-file. A server whose certificate does not verify stops the run
/// (UsageError naming --llm-ca-file) instead of being retried.
std::unique_ptr<Rater> make_openai_rater(const OpenAiOptions& options);

}  // namespace ige::llm
