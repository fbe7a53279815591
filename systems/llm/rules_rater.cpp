#include <algorithm>
#include <cstdio>
#include <sstream>
#include <utility>

#include "engine/rng.hpp"
#include "systems/llm/prompt.hpp"
#include "systems/llm/rater.hpp"
#include "systems/llm/reply.hpp"

namespace ige::llm {
namespace {

std::string between(const std::string& s, const std::string& a, const std::string& b) {
  size_t i = s.find(a);
  if (i == std::string::npos) return {};
  i += a.size();
  size_t j = s.find(b, i);
  return s.substr(i, j == std::string::npos ? std::string::npos : j - i);
}

std::vector<std::string> listed_actions(const std::string& prompt) {
  std::vector<std::string> out;
  size_t i = prompt.find(kStateEnd);
  if (i == std::string::npos) return out;
  std::istringstream in(prompt.substr(i + std::string(kStateEnd).size()));
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("- ", 0) == 0) out.push_back(line.substr(2));
  return out;
}

std::string fmt(float x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", static_cast<double>(x));
  return buf;
}

class RulesRater final : public Rater {
 public:
  RulesRater(TaskRules rules, RuleErrors errors, uint64_t seed)
      : rules_(std::move(rules)), errors_(std::move(errors)), seed_(seed) {}
  std::string backend() const override { return "rules"; }
  // The provenance every stored rating carries: the rules and how they err.
  std::string model() const override {
    char buf[96];
    std::snprintf(buf, sizeof buf, "rules-v2/%s/p%g/j%g", errors_.model.c_str(), errors_.rate,
                  errors_.jitter);
    return buf;
  }
  void rate(std::span<const RateRequest> requests, const std::vector<std::string>& actions,
            std::span<RateReply> out, const ReplyCallback& on_reply) override {
    for (size_t i = 0; i < requests.size(); ++i) {
      RateReply& r = out[i];
      r.attempts = 1;
      r.text = rules_reply_text(requests[i], rules_, errors_, seed_);
      ParsedReply p = parse_reply(r.text, actions);
      r.ok = p.ok;
      r.ratings = std::move(p.ratings);
      r.error = p.ok ? "" : "rules rater: " + p.error + " (reply: " + r.text + ")";
      if (on_reply) on_reply(i, r);
    }
  }

 private:
  TaskRules rules_;
  RuleErrors errors_;
  uint64_t seed_;
};

void apply_per_prompt(RuleAnswer& a, const RuleErrors& errors, uint64_t seed,
                      const std::string& prompt);
void apply_systematic(RuleAnswer& a, const RuleErrors& errors, uint64_t seed, bool cot);

}  // namespace

std::string rules_reply_text(const RateRequest& request, const TaskRules& rules,
                             const RuleErrors& errors, uint64_t seed) {
  const std::string& prompt = request.user;
  std::string state = between(prompt, kStateBegin, kStateEnd);
  std::vector<std::string> actions = listed_actions(prompt);
  RuleAnswer a;
  if (!rules)
    a.error = "the task has no offline rules";
  else
    a = rules(state, actions);
  if (a.error.empty() && a.ratings.size() != actions.size())
    a.error = "the task's rules rated " + std::to_string(a.ratings.size()) + " of " +
              std::to_string(actions.size()) + " actions";
  if (!a.error.empty()) return "I cannot rate this state: " + a.error + ".";
  const bool cot = prompt.find("Think step by step") != std::string::npos;
  if (errors.model == "systematic") {
    apply_systematic(a, errors, seed, cot);
  } else {
    apply_per_prompt(a, errors, seed, prompt);
  }
  std::string json = "{\"ratings\": {";
  for (size_t i = 0; i < actions.size(); ++i)
    json += (i ? ", \"" : "\"") + actions[i] + "\": " + fmt(a.ratings[i]);
  json += "}}";
  if (cot) return a.reasoning + "\n" + json;
  return json;
}

namespace {

// llm-like and flip: the modelled inaccuracy, drawn from this prompt's own stream.
void apply_per_prompt(RuleAnswer& a, const RuleErrors& errors, uint64_t seed,
                      const std::string& prompt) {
  Pcg32 rng = Pcg32::from(seed, fnv1a64(prompt));
  const bool wrong = errors.rate > 0 && rng.uniform_double() < errors.rate;
  if (wrong && errors.model == "flip") {
    for (auto& x : a.ratings) x = 1.0f - x;
  } else if (wrong && !a.plausible_wrong.empty()) {
    // A plausible mistake: that action rated 1, the ones rated best take its old rating.
    const int w = a.plausible_wrong[rng.below(static_cast<uint32_t>(a.plausible_wrong.size()))];
    const float best = *std::max_element(a.ratings.begin(), a.ratings.end());
    const float old = a.ratings[static_cast<size_t>(w)];
    for (auto& x : a.ratings)
      if (x == best && old < best) x = old;
    a.ratings[static_cast<size_t>(w)] = 1.0f;
  }
  if (errors.jitter > 0)
    for (auto& x : a.ratings)
      x = std::clamp(x + static_cast<float>(errors.jitter * rng.normal()), 0.0f, 1.0f);
}

}  // namespace

bool systematic_affected(const RuleAnswer& a, const RuleErrors& errors, uint64_t seed, bool cot) {
  if (a.position < 0 || a.misread < 0 || errors.rate <= 0) return false;
  // The band [offset, offset + rate) of the positions, wrapping around 1, the offset drawn once
  // per seed; with chain-of-thought the band's first kCotBandShare only.
  Pcg32 band = Pcg32::from(seed, fnv1a64("systematic band"));
  const double offset = band.uniform_double();
  const double width = errors.rate * (cot ? kCotBandShare : 1.0);
  double d = a.position - offset;
  if (d < 0) d += 1;
  return d < width;
}

namespace {

// systematic: a misconception over a band of the scene's feature order (RuleAnswer::position),
// graded: the misread action rated with a confidence c in [0.55, 0.95), every other rating r
// scaled to r (1 - c); draws from the stream of (seed, the state's key).
void apply_systematic(RuleAnswer& a, const RuleErrors& errors, uint64_t seed, bool cot) {
  Pcg32 rng = Pcg32::from(seed, fnv1a64(a.key));
  const double u = rng.uniform_double();  // drawn whether or not affected: one stream per key
  if (systematic_affected(a, errors, seed, cot)) {
    const float c = static_cast<float>(kSystematicConfidenceLow +
                                       (kSystematicConfidenceHigh - kSystematicConfidenceLow) * u);
    for (auto& x : a.ratings) x *= 1.0f - c;
    a.ratings[static_cast<size_t>(a.misread)] = c;
  }
  if (errors.jitter > 0)
    for (auto& x : a.ratings)
      x = std::clamp(x + static_cast<float>(errors.jitter * rng.normal()), 0.0f, 1.0f);
}

}  // namespace

std::unique_ptr<Rater> make_rules_rater(TaskRules rules, const RuleErrors& errors, uint64_t seed) {
  return std::make_unique<RulesRater>(std::move(rules), errors, seed);
}

std::unique_ptr<Rater> make_rules_rater(TaskRules rules, double flip_rate, uint64_t seed) {
  RuleErrors e;
  e.model = "flip";
  e.rate = flip_rate;
  return make_rules_rater(std::move(rules), e, seed);
}

}  // namespace ige::llm
