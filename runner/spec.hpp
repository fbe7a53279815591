#pragma once
/// What a run is, before anything runs: the scene, its flags, the training config and the policy,
/// resolved from what a user asked for (command-line flags, a config file, Python keywords) by one
/// layering rule:
///
///   trainer defaults < the scene's train_defaults < the method's < --config file < flags
///
/// The LLM-as-policy methods (llm-argmax, llm-cot-argmax) and the lambda rule are written here
/// once; the CLI, the experiment grid, the bench and Python all resolve through resolve_config.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "engine/comm.hpp"
#include "scenes/scene_args.hpp"
#include "trainers/config.hpp"

namespace ige::run {

/// How a run acts: PPO trained with its intrinsic method, or the LLM's ratings as the policy
/// (argmax, ties at random; nothing trained).
enum class Policy { Ppo, LlmArgmax, LlmCotArgmax };

/// "ppo", "llm-argmax", "llm-cot-argmax" (config.json's "policy").
const char* policy_name(Policy p);
/// The policy a --method value names: Ppo for a trainer method.
Policy policy_of_method(const std::string& method);
/// The trainer method behind a --method value: an LLM policy uses ige's rating service.
std::string trainer_method(const std::string& method);

/// The lambda rule: `lambda` is lambda_i of IGE-LLM for the ige methods (ige, ige+count, ...),
/// and the scale of the count, ICM and RND bonus for the others.
void set_lambda(train::TrainConfig& c, const std::string& method, double lambda);

/// Who rated a run's states: `name` "none" (no LLM term: rl, count, icm, rnd), "rules" (the
/// offline task-knowledge rater), "openai/MODEL" or "replay"; for the rules their error model
/// ("none" at rate 0) and rate (as %g), empty otherwise.
struct Rater {
  std::string name, error_model, error_rate;
  /// One label for tables: "none", "rules error 0 (oracle)", "rules p=0.1 llm-like",
  /// "openai/MODEL", "replay".
  std::string label() const;
};
Rater rater_of(const train::TrainConfig& c, const std::string& method);
/// rater_of(c, method).label().
std::string rater_label(const train::TrainConfig& c, const std::string& method);
/// The lambda set_lambda sets for `c`'s method.
double lambda_of(const train::TrainConfig& c);

/// What a user asked for, as text: every value as given, none resolved yet.
struct RunRequest {
  std::string scene;
  bool scene_given = true;            ///< false: `scene` is the default (a --config run's wins)
  SceneArgs scene_args;               ///< scene flags as given (without dashes)
  std::optional<std::string> method;  ///< --method, when given (or chosen by a grid)
  std::optional<double> lambda;       ///< --lambda, when given
  std::string config_file;            ///< --config, "" for none
  std::map<std::string, std::string> fields;  ///< config-field flags given: flag -> text
  bool llm_cot = false;                       ///< --llm-cot
};

/// The training config of `r` by the layering rule; throws UsageError naming the flag (or the
/// config file) on a bad value. A run's whole config.json works as --config: its "train" is read
/// as that run was trained.
train::TrainConfig resolve_config(const RunRequest& r);

/// The method `r` asks for: --method, else the config file's, else the default ("rl" unless the
/// scene says otherwise).
std::string requested_method(const RunRequest& r);

/// A run as the run library executes it.
struct RunSpec {
  std::string scene;
  SceneArgs args;
  train::TrainConfig config;
  Policy policy = Policy::Ppo;
  std::string out;    ///< the run folder
  std::string label;  ///< prefix of progress lines (a grid's cell)
  /// Go on from out/checkpoint/resume.bin: metrics.csv and updates.csv are cut back to the rows
  /// the resume file holds and the run continues from there.
  bool resume = false;
  /// With `resume`: go on from a finished run's out/checkpoint/final.bin to a larger
  /// config.env_steps (ige train --resume DIR --env-steps N).
  bool extend = false;
  /// Film one greedy episode of the checkpoint every `video_every` evaluations into
  /// out/videos/eval_STEPS.mp4 (runner/film.hpp; 0: none). On its own envs: no result changes.
  int video_every = 0;
  /// The MPI ranks the run is split over (null or one rank: this process alone). Every rank runs
  /// it with the same spec; rank 0 writes the outputs, the others write nothing.
  Comm* comm = nullptr;
};

/// The spec of `r` (out left empty: the caller names the folder). A --config that is a run's
/// config.json brings its scene and scene flags (under the given flags; another --scene given is
/// refused).
RunSpec resolve(const RunRequest& r);

/// A request from keyword arguments (Python's ige.train): each key is a scene flag of `scene`, a
/// config-field flag, or one of method, lambda, llm_cot, config ("_" for "-" in every name); an
/// unknown key throws UsageError naming the allowed ones.
RunRequest request_from_keys(const std::string& scene,
                             const std::map<std::string, std::string>& keys);

/// The default run folder of a spec: runs/SCENE-METHOD-seedN.
std::string default_out(const RunSpec& s, const std::string& method);

}  // namespace ige::run
