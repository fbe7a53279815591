#include "apps/train_flags.hpp"

#include <sstream>

#include "scenes/registry.hpp"

namespace ige::app {

namespace {

// How help names a field's type, from its default's JSON type.
const char* type_name(const nlohmann::json& v) {
  if (v.is_number_integer()) return "INT";
  if (v.is_number_float()) return "FLOAT";
  if (v.is_boolean()) return "BOOL";
  return "TEXT";
}

std::string default_text(const nlohmann::json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_float()) {
    std::ostringstream o;
    o << v.get<double>();
    return o.str();
  }
  return v.dump();
}

train::TrainConfig help_defaults(const std::string& scene) {
  // Every default shown is the one resolving applies for the scene help is about: the trainer's
  // own (trainers/config.hpp) under the scene's train_defaults.
  train::TrainConfig d;
  if (const SceneInfo* s = find_scene(scene)) train::from_json(s->train_defaults, d);
  return d;
}

}  // namespace

void TrainFlags::add_to(CLI::App* c, bool with_out, const std::string& out_help, bool llm_only) {
  cmd = c;
  scene.add_to(c);
  const train::TrainConfig d = help_defaults(scene.help_scene());
  method = d.intrinsic.method;
  lambda = d.intrinsic.lambda_ige;
  if (!llm_only)
    c->add_option("--method", method,
                  "rl, count, icm, rnd, ige, ige+count, ige+icm, ige+rnd, or the untrained LLM "
                  "policies llm-argmax, llm-cot-argmax")
        ->capture_default_str();
  if (!llm_only)
    c->add_option("--lambda", lambda,
                  "lambda of the method's intrinsic term (IGE-LLM's lambda_i; for count/icm/rnd "
                  "their scale)")
        ->capture_default_str();
  const auto& fields = train::config_fields();
  values_.assign(fields.size(), "");
  for (size_t i = 0; i < fields.size(); ++i) {
    const train::ConfigField& f = fields[i];
    if (f.flag.empty()) continue;
    if (llm_only && f.section != "llm" && f.flag != "seed" && f.flag != "threads") continue;
    const nlohmann::json v = f.get(d);
    const std::string def = default_text(v);
    auto* o = c->add_option("--" + f.flag, values_[i], f.help)->type_name(type_name(v));
    if (!def.empty()) o->default_str(def);
  }
  c->add_flag("--llm-cot", llm_cot, "chain-of-thought prompts for ige (llm-cot-argmax always)");
  if (!llm_only)
    c->add_option("--config", config_file,
                  "JSON file with any keys of DIR/config.json's \"train\"");
  if (with_out)
    c->add_option("--out", out,
                  out_help.empty() ? "run folder (default runs/SCENE-METHOD-seedN-DATE-TIME, new "
                                     "for every run); one that holds another run is refused "
                                     "(see --force, --resume)"
                                   : out_help);
  c->add_flag("--quiet", quiet, "no progress output");
}

bool TrainFlags::given(const std::string& name) const {
  auto* o = cmd->get_option_no_throw("--" + name);
  return o && o->count() > 0;
}

std::string TrainFlags::value(const std::string& name) const {
  const auto& fields = train::config_fields();
  for (size_t i = 0; i < fields.size(); ++i)
    if (fields[i].flag == name && given(name)) return values_[i];
  return "";
}

run::RunRequest TrainFlags::request() const {
  run::RunRequest r;
  r.scene = scene.scene();
  r.scene_given = scene.scene_given();
  r.scene_args = scene.args();
  // Without a config file the method is --method or its default; with one, the file's unless
  // --method is given.
  if (given("method") || config_file.empty()) r.method = method;
  if (given("lambda")) r.lambda = lambda;
  r.config_file = config_file;
  r.llm_cot = llm_cot;
  const auto& fields = train::config_fields();
  for (size_t i = 0; i < fields.size(); ++i)
    if (!fields[i].flag.empty() && given(fields[i].flag)) r.fields[fields[i].flag] = values_[i];
  return r;
}

}  // namespace ige::app
