// A scene's own output fields through its SceneInfo (step_fields, run_fields), so that the
// command line prints them without naming the scene; asking for a field a scene lacks, or handing
// a hook another scene's env, is a clear error.
#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/registry.hpp"

using namespace ige;

TEST_CASE("a scene describes its own step and run fields; a field it lacks is a clear error") {
  const SceneInfo* ds = find_scene("deepsea");
  if (!ds) return;
  Executor exec(1);
  auto env = make_env("deepsea", {{"variant", "bsuite"}, {"size", "4"}}, 1, exec);
  env->reset(1);
  int32_t a = 0;
  env->step(std::span<const int32_t>(&a, 1));
  REQUIRE(ds->step_fields);
  const nlohmann::json f = ds->step_fields(*env, 0);
  CHECK(f.at("row") == 1);
  CHECK(f.contains("col"));
  CHECK(f.contains("bad_episode"));  // bsuite's only
  auto paper = make_env("deepsea", {{"size", "4"}}, 1, exec);
  paper->reset(1);
  CHECK_FALSE(ds->step_fields(*paper, 0).contains("bad_episode"));
  // DeepSea describes no run fields: asking for one names the scene and the field.
  CHECK_THROWS_WITH_AS(ds->run_field(*env, "arm"),
                       "--scene deepsea describes no field 'arm' (it describes none)", UsageError);

  const SceneInfo* roman = find_scene("roman");
  if (!roman) return;
  auto r = make_env("roman", {{"case", "2"}, {"arm", "dynamic"}, {"perception", "truth"}}, 1, exec);
  REQUIRE(roman->run_fields);
  CHECK(roman->run_field(*r, "case") == 2);
  CHECK(roman->run_field(*r, "arm") == "dynamic");
  CHECK(roman->run_field(*r, "perception") == "truth");
  CHECK_THROWS_WITH_AS(roman->run_field(*r, "row"), "--scene roman describes no field 'row'",
                       UsageError);
  // A hook handed another scene's env says so instead of reading it as its own.
  CHECK_THROWS_WITH_AS(roman->step_fields(*env, 0),
                       "a hook of --scene roman was given an env of --scene deepsea",
                       RuntimeFailure);
  CHECK_THROWS_AS(ds->step_fields(*r, 0), RuntimeFailure);
}
