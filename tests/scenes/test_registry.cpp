// The scene registry: every scene listed with its flags, foreign flags refused the same way.
#include <doctest/doctest.h>

#include <set>
#include <string>

#include "engine/error.hpp"
#include "scenes/registry.hpp"

using namespace ige;

TEST_CASE("every scene has a name, flags with help, a maker; names and flags are unique") {
  REQUIRE_FALSE(scenes().empty());
  std::set<std::string> names;
  for (const SceneInfo* s : scenes()) {
    CHECK(names.insert(s->name).second);
    CHECK(find_scene(s->name) == s);
    CHECK(&scene_info(s->name) == s);
    CHECK(static_cast<bool>(s->make));
    CHECK(s->train_defaults.is_object());
    std::set<std::string> flags;
    for (const auto& f : s->flags) {
      CHECK_MESSAGE(flags.insert(f.name).second, s->name << " --" << f.name << " twice");
      CHECK_FALSE(f.help.empty());
      CHECK_FALSE(f.default_value.empty());
      CHECK(f.name.find("--") == std::string::npos);
    }
  }
  CHECK(find_scene("nope") == nullptr);
  CHECK_THROWS_WITH_AS(scene_info("nope"), doctest::Contains("--scene"), UsageError);
}

TEST_CASE("a flag of another scene, or of none, is refused by every scene, naming it") {
  Executor exec(1);
  for (const SceneInfo* s : scenes()) {
    CHECK_THROWS_WITH_AS(make_env(s->name, {{"bogus", "1"}}, 1, exec),
                         doctest::Contains(("--bogus is not a flag of --scene " + s->name).c_str()),
                         UsageError);
    for (const SceneInfo* other : scenes())
      for (const auto& f : other->flags) {
        if (s->has_flag(f.name)) continue;
        // The message names every scene the flag belongs to ("--scene a or --scene b").
        std::string msg;
        try {
          make_env(s->name, {{f.name, f.default_value}}, 1, exec);
        } catch (const UsageError& e) {
          msg = e.what();
        }
        CAPTURE(msg);
        const size_t owners = msg.find("(it belongs to ");
        REQUIRE(owners != std::string::npos);
        const std::string list = msg.substr(owners, msg.find(')', owners) - owners) + " ";
        CHECK(list.find("--scene " + other->name + " ") != std::string::npos);
      }
  }
}

TEST_CASE("the paper's seed counts: DeepSea 5 up to size 64, 3 above; ROMAN 5") {
  const SceneInfo& ds = scene_info("deepsea");
  REQUIRE(static_cast<bool>(ds.paper_seeds));
  CHECK(ds.paper_seeds({{"size", "8"}}) == 5);
  CHECK(ds.paper_seeds({{"size", "64"}}) == 5);
  CHECK(ds.paper_seeds({{"size", "128"}}) == 3);
  CHECK(ds.paper_seeds({{"size", "192"}}) == 3);
  const SceneInfo& roman = scene_info("roman");
  REQUIRE(static_cast<bool>(roman.paper_seeds));
  CHECK(roman.paper_seeds({{"case", "7"}}) == 5);
}
