// Filming episodes (runner/film.hpp) and `ige render --video` end to end: the videos decoded with
// libavformat (frame count, size, a HUD pixel), HUD frames against plain ones and step to step,
// ROMAN frames between decisions that leave the env's numbers as an unfilmed run's.
#include <doctest/doctest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "engine/batch_env.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "runner/evaluation.hpp"
#include "runner/film.hpp"
#include "scenes/registry.hpp"
#include "systems/render/video.hpp"

using namespace ige;
namespace fs = std::filesystem;

namespace {

struct Captured {
  std::vector<std::vector<uint8_t>> frames;
  std::vector<int64_t> clocks;
  std::vector<bool> last;
};

Captured film_episode(VecEnv& env, const run::FilmSpec& spec, uint64_t seed = 0) {
  env.reset(seed);
  run::Film film(env, spec);
  run::EnvZeroPolicy policy("oracle", env, seed, "");
  Captured c;
  film.play(
      0, seed, [&] { return policy.act(); },
      [&](const run::FilmFrame& f) {
        c.frames.emplace_back(f.rgba, f.rgba + static_cast<size_t>(f.width) * f.height * 4);
        c.clocks.push_back(f.clock);
        c.last.push_back(f.last);
      });
  return c;
}

// Runs `ige ARGS` (the build's binary), returning its exit code and its stdout + stderr.
int run_ige(const std::string& args, std::string& output) {
  const char* dir = std::getenv("IGE_BINARY_DIR");
  const std::string bin = std::string(dir ? dir : "build") + "/ige";
  const fs::path log = fs::temp_directory_path() / ("ige_test_film_" + std::to_string(::getpid()));
  const int rc = std::system((bin + " " + args + " > " + log.string() + " 2>&1").c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  output = ss.str();
  fs::remove(log);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace

TEST_CASE("DeepSea film: one frame per step, the HUD on top of the frame and changing per step") {
  Executor exec(1);
  auto env = make_env("deepsea", SceneArgs{{"size", "8"}}, 1, exec);
  run::FilmSpec spec;
  spec.width = 160, spec.height = 120;
  Captured hud = film_episode(*env, spec);
  spec.hud = false;
  Captured plain = film_episode(*env, spec);
  REQUIRE(hud.frames.size() == 8);  // the start and 7 steps
  REQUIRE(plain.frames.size() == 8);
  CHECK(hud.clocks == std::vector<int64_t>{0, 1, 2, 3, 4, 5, 6, 7});
  CHECK(hud.last.back());
  for (size_t i = 0; i < hud.frames.size(); ++i) {
    CAPTURE(i);
    CHECK(hud.frames[i] != plain.frames[i]);
    if (i > 0) CHECK(hud.frames[i] != hud.frames[i - 1]);
  }
  // Where the HUD is not, the frames are the same pixels.
  auto at = [&](const std::vector<uint8_t>& f, int x, int y) {
    return &f[(static_cast<size_t>(spec.height - 1 - y) * spec.width + x) * 4];  // bottom-up
  };
  CHECK(std::equal(at(hud.frames[3], 80, 80), at(hud.frames[3], 80, 80) + 4,
                   at(plain.frames[3], 80, 80)));
  // The last frame's banner (top right) is green: the oracle succeeded.
  const uint8_t* b = at(hud.frames.back(), spec.width - 3, 3);
  CHECK((b[1] > b[0] + 50 && b[1] > b[2] + 50));
}

TEST_CASE("ROMAN film: a frame every 100 physics steps, inside decisions, the env unchanged") {
  Executor exec(1);
  const SceneArgs args{{"case", "1"}, {"perception", "truth"}, {"episode-s", "4"}};
  auto env = make_env("roman", args, 1, exec);
  run::FilmSpec spec;
  spec.width = 64, spec.height = 48;
  spec.every = 100;
  Captured c = film_episode(*env, spec, 3);
  const uint64_t filmed_hash = env->state_hash();
  REQUIRE(c.clocks.size() >= 3);
  CHECK(c.clocks[0] == 0);
  for (size_t i = 1; i < c.clocks.size(); ++i) CHECK(c.clocks[i] == 100 * static_cast<int64_t>(i));
  // The default decision is 400 steps (the kinematic arm's 400 Hz): frames at 100, 200, 300 are
  // inside the first decision, and they differ (the arm moves).
  CHECK(c.frames[1] != c.frames[2]);
  CHECK(c.last.back());
  // The same episode unfilmed ends in the same state.
  auto twin = make_env("roman", args, 1, exec);
  twin->reset(3);
  run::EnvZeroPolicy policy("oracle", *twin, 3, "");
  for (;;) {
    int32_t a = policy.act();
    twin->step(std::span<const int32_t>(&a, 1));
    if (twin->terminated()[0] || twin->truncated()[0]) break;
  }
  CHECK(twin->state_hash() == filmed_hash);
}

TEST_CASE("ige render --video: MP4 and GIF with the frames and size asked, HUD pixels") {
  const fs::path dir =
      fs::temp_directory_path() / ("ige_test_film_dir_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const char* ext : {"mp4", "gif"}) {
    CAPTURE(ext);
    const fs::path path = dir / (std::string("deepsea.") + ext);
    std::string out;
    const int rc = run_ige(
        "render --scene deepsea --size 8 --policy oracle --episodes 2 --width 96 "
        "--height 64 --quiet --video " +
            path.string(),
        out);
    CAPTURE(out);
    REQUIRE(rc == 0);
    render::DecodedVideo v = render::read_video(path.string(), true);
    CHECK(v.frames == 16);  // two episodes of 8 frames, one after the other in the one file
    CHECK(v.width == 96);
    CHECK(v.height == 64);
    // The HUD's panel: the top-left corner is dark (the grid's open cells there are light).
    const uint8_t* p = &v.rgb[(2 * 96 + 2) * 3];
    CHECK(p[0] < 80);
    // --hud false: the same corner shows the scene (background or cells), not the panel.
    const fs::path plain = dir / (std::string("plain.") + ext);
    REQUIRE(
        run_ige("render --scene deepsea --size 8 --policy oracle --width 96 --height 64 --quiet "
                "--hud false --video " +
                    plain.string(),
                out) == 0);
    render::DecodedVideo w = render::read_video(plain.string(), true);
    CHECK(w.frames == 8);
    CHECK(std::vector<uint8_t>(v.rgb.begin(), v.rgb.begin() + w.rgb.size()) != w.rgb);
  }
  // Bad input: exit 2, one line naming the flag, no file.
  std::string out;
  CHECK(run_ige("render --scene deepsea --video " + (dir / "x.avi").string(), out) == 2);
  CHECK(out.find("--video") != std::string::npos);
  CHECK(run_ige("render --scene deepsea --width 63 --video " + (dir / "x.mp4").string(), out) == 2);
  CHECK(out.find("--width") != std::string::npos);
  CHECK(run_ige("render --scene deepsea --video /no/such/dir/x.mp4", out) == 2);
  CHECK(!fs::exists(dir / "x.avi"));
  CHECK(!fs::exists(dir / "x.mp4"));
  fs::remove_all(dir);
}

TEST_CASE("ige train --video-every: a video of the greedy policy per K evaluations, results same") {
  const fs::path dir =
      fs::temp_directory_path() / ("ige_test_film_train_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  std::string out;
  const std::string train =
      "train --scene deepsea --size 8 --method rl --env-steps 4000 --envs 16 --threads 1 "
      "--evals 4 --quiet --out ";
  REQUIRE(run_ige(train + (dir / "filmed").string() + " --video-every 2", out) == 0);
  REQUIRE(run_ige(train + (dir / "plain").string(), out) == 0);
  std::vector<std::string> videos;
  for (const auto& e : fs::directory_iterator(dir / "filmed" / "videos"))
    videos.push_back(e.path().filename().string());
  std::sort(videos.begin(), videos.end());
  CHECK(videos == std::vector<std::string>{"eval_000000002048.mp4", "eval_000000004096.mp4"});
  render::DecodedVideo v = render::read_video((dir / "filmed" / "videos" / videos.back()).string());
  CHECK(v.frames == 8);
  CHECK(v.width == 320);
  CHECK(v.height == 240);
  // metrics.csv without its timing columns (wall_s, sps): the same numbers, filmed or not.
  auto numbers = [](const fs::path& p) {
    std::ifstream in(p);
    std::string line, all;
    while (std::getline(in, line)) {
      std::stringstream ss(line);
      std::string cell;
      for (int col = 0; std::getline(ss, cell, ','); ++col)
        if (col != 1 && col != 2) all += cell + ",";
      all += "\n";
    }
    return all;
  };
  CHECK(numbers(dir / "filmed" / "metrics.csv") == numbers(dir / "plain" / "metrics.csv"));
  CHECK(numbers(dir / "plain" / "metrics.csv").size() > 100);
  CHECK(run_ige("train --scene deepsea --video-every -1 --out " + (dir / "bad").string(), out) ==
        2);
  CHECK(out.find("--video-every") != std::string::npos);
  CHECK(!fs::exists(dir / "bad"));
  fs::remove_all(dir);
}

namespace {
// A scene with no shapes (no SceneGeometry): nothing to film.
class Shapeless final : public BatchEnv {
 public:
  explicit Shapeless(Executor& exec) : BatchEnv(1, exec, /*max_episode_steps=*/1) {
    TaskInfo t;
    t.scene = "shapeless";
    t.action_names = {"a"};
    finalize(Space::box({1}, 0, 1), Space::discrete(1, {"a"}), std::move(t));
  }
  bool is_success(int, double) const override { return false; }

 private:
  void reset_env(int env, Pcg32&) override { obs_row(env)[0] = 0; }
};
}  // namespace

TEST_CASE("film: a scene without geometry is refused, naming it and SceneGeometry") {
  Executor exec(1);
  Shapeless env(exec);
  run::FilmSpec spec;
  CHECK_THROWS_WITH_AS(run::Film(env, spec),
                       "--scene shapeless has no scene geometry (SceneGeometry), which a film "
                       "needs",
                       UsageError);
}
