// The run library (runner/): the resolve step's layering rule, the LLM-policy mapping and the
// lambda rule, keyword requests, the metrics schemas and CsvTable, the npz export, and a run
// stopped at an update boundary and resumed against an unbroken one.
#include <doctest/doctest.h>
#include <zip.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "engine/durable_file.hpp"
#include "engine/error.hpp"
#include "runner/metrics.hpp"
#include "runner/npz.hpp"
#include "runner/record.hpp"
#include "runner/spec.hpp"
#include "runner/training.hpp"
#include "runner/version.hpp"

namespace fs = std::filesystem;
using namespace ige;

namespace {

fs::path temp_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("ige-test-runner-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::string s;
  REQUIRE(read_whole_file(p, s));
  return s;
}

// metrics.csv without its times (wall_s, sps), updates.csv without sps.
std::string without_columns(const std::string& text, const std::vector<std::string>& drop) {
  const run::CsvTable t = run::CsvTable::parse(text, "csv");
  std::string header = text.substr(0, text.find('\n'));
  std::vector<std::string> cols;
  std::stringstream in(header);
  for (std::string c; std::getline(in, c, ',');)
    if (std::find(drop.begin(), drop.end(), c) == drop.end()) cols.push_back(c);
  std::string out;
  for (size_t r = 0; r < t.rows(); ++r) {
    for (const auto& c : cols) out += t.text(r, c) + ",";
    out += "\n";
  }
  return out;
}

run::RunSpec small_run(const fs::path& out, const std::string& method) {
  run::RunRequest r;
  r.scene = "deepsea";
  r.scene_args = {{"size", "10"}};
  r.method = method;
  r.fields = {{"env-steps", "49152"}, {"envs", "256"}, {"threads", "2"}, {"evals", "6"}};
  run::RunSpec s = run::resolve(r);
  s.out = out.string();
  return s;
}

}  // namespace

TEST_CASE("resolve: defaults < scene < method < config file < flags") {
  const fs::path d = temp_dir("resolve");
  run::RunRequest r;
  r.scene = "deepsea";
  r.method = "rnd";  // the method's own defaults: two value heads
  train::TrainConfig c = run::resolve_config(r);
  CHECK(c.ppo.intrinsic_head);
  CHECK(c.intrinsic.method == "rnd");
  // A config file goes over the method's defaults, a flag over the file.
  std::ofstream(d / "cfg.json") << R"({"ppo": {"intrinsic_head": false}, "env_steps": 1234})";
  r.config_file = (d / "cfg.json").string();
  c = run::resolve_config(r);
  CHECK_FALSE(c.ppo.intrinsic_head);
  CHECK(c.env_steps == 1234);
  r.fields["env-steps"] = "777";
  CHECK(run::resolve_config(r).env_steps == 777);
  // Without --method, the file's method and its defaults.
  std::ofstream(d / "m.json") << R"({"intrinsic": {"method": "rnd"}})";
  run::RunRequest f;
  f.scene = "deepsea";
  f.config_file = (d / "m.json").string();
  CHECK(run::resolve_config(f).ppo.intrinsic_head);
  CHECK(run::requested_method(f) == "rnd");
  // Bad values name the flag.
  r.fields["env-steps"] = "many";
  CHECK_THROWS_WITH_AS(run::resolve_config(r), doctest::Contains("--env-steps"), UsageError);
  fs::remove_all(d);
}

TEST_CASE("the LLM-policy mapping and the lambda rule, written once") {
  CHECK(run::policy_of_method("llm-argmax") == run::Policy::LlmArgmax);
  CHECK(run::policy_of_method("llm-cot-argmax") == run::Policy::LlmCotArgmax);
  CHECK(run::policy_of_method("ige") == run::Policy::Ppo);
  CHECK(run::trainer_method("llm-cot-argmax") == "ige");
  CHECK(std::string(run::policy_name(run::Policy::LlmArgmax)) == "llm-argmax");
  run::RunRequest r;
  r.scene = "deepsea";
  r.method = "llm-cot-argmax";
  run::RunSpec s = run::resolve(r);
  CHECK(s.policy == run::Policy::LlmCotArgmax);
  CHECK(s.config.intrinsic.method == "ige");
  CHECK(s.config.llm.cot);
  // --lambda: IGE-LLM's lambda_i for the ige methods, the bonus scale for the others.
  r.method = "ige+count";
  r.lambda = 0.25;
  train::TrainConfig c = run::resolve_config(r);
  CHECK(c.intrinsic.lambda_ige == 0.25);
  CHECK(run::lambda_of(c) == 0.25);
  r.method = "count";
  c = run::resolve_config(r);
  CHECK(c.intrinsic.lambda_count == 0.25);
  CHECK(c.intrinsic.lambda_rnd == 0.25);
  CHECK(c.intrinsic.lambda_ige != 0.25);
}

TEST_CASE("keyword requests: scene flags, config fields, and unknown keys named") {
  run::RunRequest r = run::request_from_keys(
      "deepsea", {{"size", "8"}, {"env_steps", "100"}, {"method", "ige"}, {"lambda", "0.5"}});
  CHECK(r.scene_args.at("size") == "8");
  CHECK(r.fields.at("env-steps") == "100");
  CHECK(*r.method == "ige");
  CHECK(*r.lambda == 0.5);
  CHECK_THROWS_WITH_AS(run::request_from_keys("deepsea", {{"metod", "rl"}}),
                       doctest::Contains("--metod"), UsageError);
  CHECK_THROWS_AS(run::request_from_keys("nosuchscene", {}), UsageError);
}

TEST_CASE("metrics.csv's schema: the historical bytes, read back by name") {
  train::MetricsRow r;
  r.env_steps = 16384, r.wall_s = 0.0384, r.sps = 426914.84, r.eval_return = 0.5;
  r.eval_success = 1, r.train_return = 0.00275, r.intrinsic_mean = 0.0114807, r.w_i = 0.75;
  r.llm_queries = 45, r.dict_hits = 15353, r.dict_size = 45;
  r.eval_return_sample = 0.25, r.eval_success_sample = 0;
  r.eval_progress = 0.625, r.eval_progress_sample = 0.5;
  // The historical columns keep their bytes and places; eval_progress and eval_progress_sample
  // (partial progress) come after them.
  CHECK(run::metrics_header() ==
        "env_steps,wall_s,sps,eval_return,eval_success,train_return,intrinsic_mean,w_i,"
        "llm_queries,dict_hits,dict_size,eval_return_sample,eval_success_sample,eval_progress,"
        "eval_progress_sample\n");
  CHECK(run::metrics_line(r) ==
        "16384,0.038,426914.8,0.500000,1.000000,0.002750,0.0114807,0.750000,45,15353,45,"
        "0.250000,0.000000,0.625000,0.500000\n");
  r.eval_return_sample = r.eval_success_sample = std::nan("");
  r.eval_progress = r.eval_progress_sample = std::nan("");
  const std::string line = run::metrics_line(r);
  CHECK(line.substr(line.size() - 5) == ",,,,\n");  // not evaluated: empty fields
  const run::CsvTable t = run::CsvTable::parse(run::metrics_header() + line, "m");
  REQUIRE(t.rows() == 1);
  CHECK(t.text(0, "dict_hits") == "15353");
  CHECK(*t.number(0, "eval_success") == 1.0);
  CHECK_FALSE(t.number(0, "eval_return_sample").has_value());
  CHECK(t.text(0, "no_such_column").empty());
  CHECK(run::metrics_json(r)["eval_return_sample"].is_null());
  // An older file without the sampled columns reads them as empty.
  const run::CsvTable old = run::CsvTable::parse("env_steps,eval_success\n5,0.5\n", "old");
  CHECK(old.text(0, "eval_success_sample").empty());
  CHECK_FALSE(old.number(0, "eval_progress").has_value());
  CHECK(run::metrics_json(r)["eval_progress"].is_null());
  const std::string uh = run::updates_header();
  CHECK(run::update_columns().size() ==
        static_cast<size_t>(std::count(uh.begin(), uh.end(), ',') + 1));
}

TEST_CASE("policy.npz: one .npy member per array, stored") {
  const fs::path d = temp_dir("npz");
  train::ActorCritic ac(5, 3, {8, 4}, true, 5.0f);
  ac.init(1);
  const std::string path = (d / "policy.npz").string();
  run::write_policy_npz(path, ac);
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_RDONLY, &err);
  REQUIRE(z != nullptr);
  CHECK(zip_get_num_entries(z, 0) == 16);  // 3 layers x 2 x 2 networks, mean, var, clip, norm
  zip_stat_t st;
  REQUIRE(zip_stat(z, "actor_w1.npy", 0, &st) == 0);
  zip_file_t* f = zip_fopen(z, "actor_w1.npy", 0);
  REQUIRE(f != nullptr);
  std::string bytes(st.size, '\0');
  CHECK(zip_fread(f, bytes.data(), st.size) == static_cast<zip_int64_t>(st.size));
  zip_fclose(f);
  zip_close(z);
  CHECK(bytes.rfind("\x93NUMPY", 0) == 0);
  const size_t header =
      10 + static_cast<unsigned char>(bytes[8]) + 256 * static_cast<unsigned char>(bytes[9]);
  CHECK(header % 64 == 0);
  CHECK(bytes.find("'shape': (8,4)") != std::string::npos);
  REQUIRE(bytes.size() == header + 8 * 4 * sizeof(float));
  // Layer 1's weights follow layer 0's weights and biases in the flat parameters.
  float w;
  std::memcpy(&w, bytes.data() + header, sizeof w);
  CHECK(w == ac.actor.params()[5 * 8 + 8]);
  fs::remove_all(d);
}

TEST_CASE("a run stopped at an update boundary resumes to the unbroken run's files") {
  const fs::path d = temp_dir("stop");
  const run::RunSpec whole = small_run(d / "whole", "ige");
  const nlohmann::json full = run::run_training(whole);
  CHECK(full["completed"] == true);
  CHECK(full["ige"]["git_commit"] == run::git_commit());
  CHECK_FALSE(fs::exists(d / "whole" / "checkpoint" / "resume.bin"));

  run::RunSpec part = small_run(d / "part", "ige");
  run::RunCallbacks cb;
  int updates = 0;
  cb.on_update = [&](const train::UpdateStats&) { ++updates; };
  cb.stop_requested = [&] { return updates >= 3; };
  const nlohmann::json stopped = run::run_training(part, cb);
  CHECK(updates == 3);
  CHECK(stopped["completed"] == false);
  CHECK(stopped["interrupted"] == true);
  CHECK(stopped["resume"] == run::resume_command(part.out));
  CHECK(fs::exists(d / "part" / "checkpoint" / "resume.bin"));  // without --checkpoint-every
  CHECK_FALSE(run::run_completed(part.out));

  run::RunSpec again = run::resume_spec(part.out, 1);  // another thread count: the same numbers
  const nlohmann::json done = run::run_training(again);
  CHECK(done["completed"] == true);
  CHECK(slurp(d / "part" / "checkpoint" / "policy.json") ==
        slurp(d / "whole" / "checkpoint" / "policy.json"));
  CHECK(without_columns(slurp(d / "part" / "metrics.csv"), {"wall_s", "sps"}) ==
        without_columns(slurp(d / "whole" / "metrics.csv"), {"wall_s", "sps"}));
  CHECK(without_columns(slurp(d / "part" / "updates.csv"), {"sps"}) ==
        without_columns(slurp(d / "whole" / "updates.csv"), {"sps"}));
  CHECK(run::CsvTable::read((d / "whole" / "updates.csv").string()).rows() == 12);
  CHECK_THROWS_WITH_AS(run::resume_spec(part.out, 0), doctest::Contains("has finished"),
                       UsageError);
  fs::remove_all(d);
}

TEST_CASE("a run that failed past its last resume file resumes from it, its later rows cut") {
  const fs::path d = temp_dir("crash");
  run::RunSpec whole = small_run(d / "whole", "rl");
  whole.config.checkpoint_every = 2;
  run::run_training(whole);
  run::RunSpec part = small_run(d / "part", "rl");
  part.config.checkpoint_every = 2;
  run::RunCallbacks cb;
  int updates = 0;
  cb.on_update = [&](const train::UpdateStats&) {
    if (++updates == 5) throw RuntimeFailure("a crash after update 5's row");
  };
  CHECK_THROWS_AS(run::run_training(part, cb), RuntimeFailure);
  CHECK(run::CsvTable::read((d / "part" / "updates.csv").string()).rows() == 5);
  CHECK(run::read_summary(part.out)["completed"] == false);
  run::run_training(run::resume_spec(part.out, 0));  // from update 4's resume file
  CHECK(without_columns(slurp(d / "part" / "updates.csv"), {"sps"}) ==
        without_columns(slurp(d / "whole" / "updates.csv"), {"sps"}));
  CHECK(without_columns(slurp(d / "part" / "metrics.csv"), {"wall_s", "sps"}) ==
        without_columns(slurp(d / "whole" / "metrics.csv"), {"wall_s", "sps"}));
  CHECK(slurp(d / "part" / "checkpoint" / "policy.json") ==
        slurp(d / "whole" / "checkpoint" / "policy.json"));
  fs::remove_all(d);
}

TEST_CASE("an LLM-argmax run records its one evaluation and no trainer files") {
  const fs::path d = temp_dir("llm");
  const run::RunSpec s = small_run(d / "llm", "llm-argmax");
  const nlohmann::json j = run::run_training(s);
  CHECK(j["method"] == "llm-argmax");
  CHECK(run::CsvTable::read((d / "llm" / "metrics.csv").string()).rows() == 1);
  CHECK_FALSE(fs::exists(d / "llm" / "updates.csv"));
  const nlohmann::json cfg = nlohmann::json::parse(slurp(d / "llm" / "config.json"));
  CHECK(cfg["policy"] == "llm-argmax");
  CHECK(cfg["ige"]["version"] == run::version());
  fs::remove_all(d);
}

TEST_CASE("rater_label names who rated a run's states, for tables") {
  train::TrainConfig c;
  CHECK(run::rater_label(c, "rl") == "none");
  CHECK(run::rater_label(c, "rnd") == "none");
  CHECK(run::rater_label(c, "ige") == "rules error 0 (oracle)");
  CHECK(run::rater_label(c, "llm-argmax") == "rules error 0 (oracle)");
  c.llm.error_rate = 0.1;
  CHECK(run::rater_label(c, "ige+count") == "rules p=0.1 llm-like");
  c.llm.error_model = "systematic";
  CHECK(run::rater_label(c, "ige") == "rules p=0.1 systematic");
  c.llm.backend = "openai";
  c.llm.model = "gpt-4o";
  CHECK(run::rater_label(c, "ige") == "openai/gpt-4o");
  CHECK(run::rater_label(c, "count") == "none");
}
