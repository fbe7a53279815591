// Scene flags as data (scenes/scene_flags.hpp): a scene's help, defaults and parsing come from one
// table, and every flag its help shows is one its parser reads.
#include <doctest/doctest.h>

#include <set>
#include <string>

#include "engine/error.hpp"
#include "scenes/registry.hpp"
#include "scenes/scene_flags.hpp"

using namespace ige;

namespace {

enum class Mode { kFast, kSlow };

struct Toy {
  int n = 3;
  double x = 0.5;
  bool on = false;
  Mode mode = Mode::kSlow;
  int w = 4, h = 3;
  std::string file;
};

SceneFlagTable<Toy> toy_table() {
  SceneFlagTable<Toy> t;
  t.integer("n", "a count, 1 to 9", &Toy::n, 1, 9)
      .real("x", "a share, 0 to 1", &Toy::x, 0.0, 1.0)
      .boolean("on", "a switch", &Toy::on)
      .one_of(
          "mode", "fast or slow", "a mode", &Toy::mode,
          std::vector<std::pair<std::string, Mode>>{{"fast", Mode::kFast}, {"slow", Mode::kSlow}})
      .size("px", "an image", &Toy::w, &Toy::h, 2, 2, 64, 48)
      .path(
          "file", "a file", &Toy::file, [] { return std::string("/default"); }, "the shipped one");
  return t;
}

}  // namespace

TEST_CASE("a scene flag table gives the help, the defaults and the parsing from one row each") {
  const auto t = toy_table();
  const std::vector<SceneFlag> flags = t.flags();
  REQUIRE(flags.size() == 6);
  // Help: the name, the help text, the default read from a default-built config, the type.
  auto row = [&](size_t k) {
    return flags[k].name + "|" + flags[k].help + "|" + flags[k].default_value + "|" + flags[k].type;
  };
  CHECK(row(0) == "n|a count, 1 to 9|3|INT");
  CHECK(row(1) == "x|a share, 0 to 1|0.5|FLOAT");
  CHECK(row(2) == "on|a switch|false|BOOL");
  CHECK(row(3) == "mode|fast or slow|slow|{fast,slow}");
  CHECK(row(4) == "px|an image|4x3|WxH");
  CHECK(row(5) == "file|a file|the shipped one|PATH");
  // Defaults: nothing given is the default config (the path's fallback applied).
  const Toy d = t.parse({});
  CHECK(d.n == 3);
  CHECK(d.x == 0.5);
  CHECK(!d.on);
  CHECK(d.mode == Mode::kSlow);
  CHECK(d.w * 100 + d.h == 403);
  CHECK(d.file == "/default");
  // Parsing: each row sets its member.
  const Toy g = t.parse(
      {{"n", "9"}, {"x", "1"}, {"on", "true"}, {"mode", "fast"}, {"px", "64x48"}, {"file", "/f"}});
  CHECK(g.n == 9);
  CHECK(g.x == 1.0);
  CHECK(g.on);
  CHECK(g.mode == Mode::kFast);
  CHECK(g.w * 100 + g.h == 6448);
  CHECK(g.file == "/f");
  // A bad value is a usage error naming the flag and what is allowed, on one line.
  auto error = [&](const std::string& flag, const std::string& value) {
    try {
      t.parse({{flag, value}});
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK(error("n", "10") == "--n: 10 is out of range; allowed: 1 to 9");
  CHECK(error("n", "two") == "--n: 'two' is not an integer; allowed: 1 to 9");
  CHECK(error("x", "2").rfind("--x: '2' is not a number in 0", 0) == 0);
  CHECK(error("on", "yes") == "--on: 'yes' is not a boolean; allowed: true, false");
  CHECK(error("mode", "warp") == "--mode: 'warp' is not a mode; allowed: fast, slow");
  CHECK(error("px", "65x48") ==
        "--px: '65x48' is not an image size; give WIDTHxHEIGHT, 2x2 to 64x48 (e.g. 4x3)");
}

TEST_CASE("every flag a scene's help shows is one its parser reads, and no other") {
  Executor exec(1);
  for (const SceneInfo* s : scenes()) {
    CAPTURE(s->name);
    std::set<std::string> names;
    for (const SceneFlag& f : s->flags) {
      CAPTURE(f.name);
      CHECK(names.insert(f.name).second);  // each flag once
      CHECK(!f.help.empty());
      CHECK(!f.default_value.empty());
      if (f.type == "PATH") continue;  // any text names a path (the scene checks it when it loads)
      // A value of no type is refused by the flag's own row, naming it.
      const std::string named = "--" + f.name + ": ";
      CHECK_THROWS_WITH_AS(make_env(s->name, {{f.name, "%bad%"}}, 1, exec),
                           doctest::Contains(named.c_str()), UsageError);
    }
  }
}
