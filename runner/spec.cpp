#include "runner/spec.hpp"

#include <cstdio>

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "engine/error.hpp"
#include "scenes/registry.hpp"

namespace ige::run {

const char* policy_name(Policy p) {
  switch (p) {
    case Policy::LlmArgmax:
      return "llm-argmax";
    case Policy::LlmCotArgmax:
      return "llm-cot-argmax";
    case Policy::Ppo:
      break;
  }
  return "ppo";
}

Policy policy_of_method(const std::string& method) {
  if (method == "llm-argmax") return Policy::LlmArgmax;
  if (method == "llm-cot-argmax") return Policy::LlmCotArgmax;
  return Policy::Ppo;
}

std::string trainer_method(const std::string& method) {
  return policy_of_method(method) == Policy::Ppo ? method : "ige";  // same rating service
}

void set_lambda(train::TrainConfig& c, const std::string& method, double lambda) {
  if (train::method_uses_llm(trainer_method(method)))
    c.intrinsic.lambda_ige = lambda;
  else
    c.intrinsic.lambda_count = c.intrinsic.lambda_icm = c.intrinsic.lambda_rnd = lambda;
}

Rater rater_of(const train::TrainConfig& c, const std::string& method) {
  // The ige* methods and the LLM policies (llm-argmax, llm-cot-argmax) rate states.
  if (!train::method_uses_llm(method) && policy_of_method(method) == Policy::Ppo)
    return {"none", "", ""};
  const train::LlmConfig& l = c.llm;
  if (l.backend == "openai") return {"openai/" + l.model, "", ""};
  if (l.backend != "rules") return {l.backend, "", ""};
  char b[32];
  std::snprintf(b, sizeof b, "%g", l.error_rate);
  return {"rules", l.error_rate > 0 ? l.error_model : "none", b};
}

std::string Rater::label() const {
  if (name != "rules") return name;
  if (error_model == "none") return "rules error 0 (oracle)";
  return "rules p=" + error_rate + " " + error_model;
}

std::string rater_label(const train::TrainConfig& c, const std::string& method) {
  return rater_of(c, method).label();
}

double lambda_of(const train::TrainConfig& c) {
  return train::method_uses_llm(c.intrinsic.method) ? c.intrinsic.lambda_ige
                                                    : c.intrinsic.lambda_count;
}

namespace {

// A flag's text as a JSON value of the field's type (from its default's), or UsageError.
nlohmann::json parse_flag(const std::string& flag, const std::string& text,
                          const nlohmann::json& like) {
  if (like.is_string()) return text;
  char* end = nullptr;
  errno = 0;
  if (like.is_number_unsigned()) {
    const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno == ERANGE || text[0] == '-')
      throw UsageError("--" + flag + ": '" + text + "' is not a non-negative integer");
    return static_cast<uint64_t>(v);
  }
  if (like.is_number_integer()) {
    const long long v = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno == ERANGE)
      throw UsageError("--" + flag + ": '" + text + "' is not an integer");
    return v;
  }
  if (like.is_number_float()) {
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || errno == ERANGE)
      throw UsageError("--" + flag + ": '" + text + "' is not a number");
    return v;
  }
  if (like.is_boolean()) {
    if (text == "true" || text == "1") return true;
    if (text == "false" || text == "0") return false;
    throw UsageError("--" + flag + ": '" + text + "' is not a boolean; allowed: true, false");
  }
  throw UsageError("--" + flag + ": this field takes a config file");
}

// The config file's "train" object (a run's config.json is read as that run was trained).
nlohmann::json read_whole_config(const std::string& path) {
  if (std::filesystem::is_directory(path))
    throw UsageError("--config: '" + path +
                     "' is a folder; give a JSON file (a run's "
                     "config.json works)");
  std::ifstream in(path);
  if (!in) throw UsageError("--config: cannot read '" + path + "'");
  nlohmann::json file = nlohmann::json::parse(in, nullptr, false);
  if (file.is_discarded() || !file.is_object())
    throw UsageError("--config: '" + path + "' is not a JSON object");
  return file;
}

nlohmann::json read_config_file(const std::string& path) {
  nlohmann::json file = read_whole_config(path);
  if (file.contains("train")) file = train::upgrade_run_config(file["train"]);
  return file;
}

}  // namespace

std::string requested_method(const RunRequest& r) {
  if (r.method) return *r.method;
  if (!r.config_file.empty()) {
    const nlohmann::json file = read_config_file(r.config_file);
    if (file.contains("intrinsic") && file["intrinsic"].contains("method") &&
        file["intrinsic"]["method"].is_string())
      return file["intrinsic"]["method"].get<std::string>();
  }
  train::TrainConfig d;
  train::from_json(scene_info(r.scene).train_defaults, d);
  return d.intrinsic.method;
}

train::TrainConfig resolve_config(const RunRequest& r) {
  train::TrainConfig c;
  train::from_json(scene_info(r.scene).train_defaults, c);
  // The method: --method (or the default without a config file), else the config file's; its
  // own defaults go under the file and the flags.
  const bool flag_method = r.method.has_value() || r.config_file.empty();
  const std::string asked = r.method.value_or(c.intrinsic.method);
  const std::string m = trainer_method(asked);
  nlohmann::json file;
  if (!r.config_file.empty()) file = read_config_file(r.config_file);
  std::string defaults_of = flag_method ? m : "";
  if (!flag_method && file.contains("intrinsic") && file["intrinsic"].contains("method") &&
      file["intrinsic"]["method"].is_string())  // a wrong type is refused by from_json below
    defaults_of = file["intrinsic"]["method"].get<std::string>();
  train::from_json(train::method_train_defaults(defaults_of), c);
  if (!r.config_file.empty()) train::from_json(file, c);
  if (flag_method) c.intrinsic.method = m;
  if (r.lambda) {
    if (!(*r.lambda >= 0)) throw UsageError("--lambda: must be >= 0");
    set_lambda(c, c.intrinsic.method, *r.lambda);
  }
  for (const train::ConfigField& f : train::config_fields()) {
    if (f.flag.empty()) continue;
    auto it = r.fields.find(f.flag);
    if (it == r.fields.end()) continue;
    const nlohmann::json v = parse_flag(f.flag, it->second, f.get(c));
    f.set(c, v);
    if (f.get(c) != v) throw UsageError("--" + f.flag + ": " + it->second + " is out of range");
  }
  if (r.llm_cot || policy_of_method(asked) == Policy::LlmCotArgmax) c.llm.cot = true;
  train::validate(c);
  return c;
}

RunSpec resolve(const RunRequest& req) {
  RunRequest r = req;
  // A run's whole config.json as --config: its scene and scene flags under the given ones, so
  // the run it describes is the one trained (not its training config on another scene).
  if (!r.config_file.empty()) {
    const nlohmann::json file = read_whole_config(r.config_file);
    if (file.contains("scene") && file["scene"].is_string()) {
      const std::string scene = file["scene"].get<std::string>();
      if (scene != r.scene) {
        if (r.scene_given)
          throw UsageError("--config: '" + r.config_file + "' is a run of --scene " + scene +
                           ", not of --scene " + r.scene + "; drop one of them");
        r.scene = scene;
      }
      if (file.contains("scene_args") && file["scene_args"].is_object())
        for (const auto& [k, v] : file["scene_args"].items())
          if (v.is_string() && !r.scene_args.count(k)) r.scene_args[k] = v.get<std::string>();
    }
  }
  RunSpec s;
  s.scene = r.scene;
  scene_info(r.scene);  // an unknown scene fails here, naming the allowed ones
  s.args = r.scene_args;
  s.config = resolve_config(r);
  s.policy = policy_of_method(r.method.value_or(""));
  return s;
}

RunRequest request_from_keys(const std::string& scene,
                             const std::map<std::string, std::string>& keys) {
  const SceneInfo& info = scene_info(scene);
  RunRequest r;
  r.scene = scene;
  for (const auto& [key, text] : keys) {
    std::string flag = key;
    for (char& ch : flag)
      if (ch == '_') ch = '-';
    if (flag == "method") {
      r.method = text;
    } else if (flag == "lambda") {
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (text.empty() || *end) throw UsageError("lambda: '" + text + "' is not a number");
      r.lambda = v;
    } else if (flag == "llm-cot") {
      if (text != "true" && text != "false")
        throw UsageError("llm_cot: '" + text + "' is not a boolean");
      r.llm_cot = text == "true";
    } else if (flag == "config") {
      r.config_file = text;
    } else if (info.has_flag(flag)) {
      r.scene_args[flag] = text;
    } else {
      bool field = false;
      for (const train::ConfigField& f : train::config_fields()) field = field || f.flag == flag;
      if (!field) {
        std::string allowed = "method, lambda, llm_cot, config";
        for (const SceneFlag& f : info.flags) allowed += ", " + f.name;
        for (const train::ConfigField& f : train::config_fields())
          if (!f.flag.empty()) allowed += ", " + f.flag;
        for (char& ch : allowed)
          if (ch == '-') ch = '_';
        throw UsageError("--" + flag + ": not a training key of --scene " + scene +
                         "; allowed: " + allowed);
      }
      r.fields[flag] = text;
    }
  }
  return r;
}

std::string default_out(const RunSpec& s, const std::string& method) {
  return "runs/" + s.scene + "-" + method + "-seed" + std::to_string(s.config.seed);
}

}  // namespace ige::run
