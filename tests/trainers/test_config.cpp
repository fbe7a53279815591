// Trainers: the training configuration (JSON, flags, older runs' configs).
#include <doctest/doctest.h>

#include <set>
#include <string>

#include "engine/error.hpp"
#include "trainers/config.hpp"

using namespace ige;
using namespace ige::train;

TEST_CASE("config: JSON round trip, unknown keys and bad values are rejected") {
  TrainConfig c;
  c.ppo.lr = 0.01;
  c.intrinsic.method = "ige+icm";
  TrainConfig d;
  from_json(to_json(c), d);
  CHECK(to_json(d) == to_json(c));
  CHECK_THROWS_AS(from_json(nlohmann::json{{"ppo", {{"learning_rate", 1}}}}, d), UsageError);
  TrainConfig bad;
  bad.intrinsic.method = "magic";
  CHECK_THROWS_AS(validate(bad), UsageError);
  bad = TrainConfig{};
  bad.intrinsic.lambda_ige = -1;
  CHECK_THROWS_AS(validate(bad), UsageError);
  bad = TrainConfig{};
  bad.env_steps = 0;
  CHECK_THROWS_AS(validate(bad), UsageError);
  bad = TrainConfig{};
  bad.ppo.intrinsic_head = true;  // with rl the second head learns a return of 0
  validate(bad);
  bad.ppo.gamma_intrinsic = 1.5;
  CHECK_THROWS_AS(validate(bad), UsageError);
}

TEST_CASE("config: numbers outside a field's type are refused, whole numbers as 1e6 taken") {
  TrainConfig c;
  // Found by tests/fuzz/fuzz_config.cpp: get<int> on 1e48 was undefined behaviour.
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"eval_envs": 1e48})"), c), UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"evals": 4294967296})"), c), UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"seed": -1})"), c), UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"ppo": {"hidden": [32.5]}})"), c),
                  UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"ppo": {"num_envs": 2.5}})"), c), UsageError);
  from_json(nlohmann::json::parse(R"({"env_steps": 1e6, "ppo": {"hidden": [32.0, 16]}})"), c);
  CHECK(c.env_steps == 1000000);
  CHECK(c.ppo.hidden == std::vector<int>{32, 16});
}

TEST_CASE("config: every field declared once; each round-trips through JSON on its own") {
  std::set<std::string> paths, flags;
  const TrainConfig base;
  const nlohmann::json j = to_json(base);
  size_t leaves = 0;
  for (auto it = j.begin(); it != j.end(); ++it) leaves += it->is_object() ? it->size() : 1;
  CHECK(leaves == config_fields().size());  // to_json writes exactly the table
  for (const ConfigField& f : config_fields()) {
    CAPTURE(f.key);
    CHECK(paths.insert(f.section + "." + f.key).second);
    if (!f.flag.empty()) {
      CHECK(flags.insert(f.flag).second);
      CHECK_FALSE(f.help.empty());
    }
    // Change this one field (a value of its own type, unlike the default), write, read back.
    nlohmann::json v = f.get(base);
    if (v.is_boolean())
      v = !v.get<bool>();
    else if (v.is_number_float())
      v = v.get<double>() + 0.25;
    else if (v.is_number_integer())
      v = v.get<int64_t>() + 3;
    else if (v.is_string())
      v = v.get<std::string>() + "x";
    else if (v.is_array())
      v = std::vector<int>{7, 5};
    TrainConfig c;
    f.set(c, v);
    CHECK(f.get(c) == v);
    TrainConfig d;
    from_json(to_json(c), d);
    CHECK(f.get(d) == v);
    CHECK(to_json(d) == to_json(c));
    // A value of the wrong type is refused, naming the key.
    nlohmann::json wrong = nlohmann::json::object();
    (f.section.empty() ? wrong[f.key] : wrong[f.section][f.key]) =
        v.is_string() ? nlohmann::json(3) : nlohmann::json("three");
    TrainConfig e;
    CHECK_THROWS_WITH_AS(from_json(wrong, e), doctest::Contains(f.key.c_str()), UsageError);
  }
}

TEST_CASE("config: a run written before llm.error_model read as it was trained (flip)") {
  nlohmann::json old = to_json(TrainConfig{});
  old["llm"].erase("error_model");
  old["llm"].erase("jitter");
  old["llm"]["error_rate"] = 0.2;
  nlohmann::json up = upgrade_run_config(old);
  CHECK(up["llm"]["error_model"] == "flip");
  CHECK(up["llm"]["jitter"] == 0.0);
  old["llm"]["error_rate"] = 0.0;  // no errors: the model does not matter, today's default
  CHECK(upgrade_run_config(old) == to_json(TrainConfig{}));
  CHECK_THROWS_AS(upgrade_run_config(nlohmann::json{{"ppo", {{"bogus", 1}}}}), UsageError);
}

TEST_CASE("config: a run written before staggered starts read as unstaggered") {
  TrainConfig c;
  c.ppo.stagger_steps = -1;  // DeepSea's default today
  nlohmann::json old = to_json(c);
  old["ppo"].erase("stagger_steps");
  CHECK(upgrade_run_config(old)["ppo"]["stagger_steps"] == 0);
  CHECK(upgrade_run_config(to_json(c))["ppo"]["stagger_steps"] == -1);
}

TEST_CASE("config: a run written before llm.temperature asked at temperature 0") {
  nlohmann::json old = to_json(TrainConfig{});
  CHECK(old["llm"]["temperature"] == 0.7);  // today's default
  old["llm"].erase("temperature");
  CHECK(upgrade_run_config(old) == to_json(TrainConfig{}));  // rules: never read, kept
  old["llm"]["backend"] = "openai";
  CHECK(upgrade_run_config(old)["llm"]["temperature"] == 0.0);
  TrainConfig bad;
  bad.llm.temperature = 2.5;
  CHECK_THROWS_WITH_AS(validate(bad), doctest::Contains("--llm-temperature"), UsageError);
}
