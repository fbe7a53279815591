// Videos (MP4 through libavcodec, GIF through giflib) decoded back with libavformat: frame count,
// size and colours; bad paths refused; no half-written file left. And the HUD's text.
#include <doctest/doctest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <vector>

#include "engine/error.hpp"
#include "systems/render/hud.hpp"
#include "systems/render/video.hpp"

using namespace ige;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("ige_test_video_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

// Frame k: the left half red, the right half blue, and a white square that moves right by 4
// pixels a frame; RGBA, rows top-down.
std::vector<uint8_t> frame(int w, int h, int k) {
  std::vector<uint8_t> f(static_cast<size_t>(w) * h * 4, 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &f[(static_cast<size_t>(y) * w + x) * 4];
      const bool square = x >= 4 * k && x < 4 * k + 8 && y >= 4 && y < 12;
      p[0] = square ? 255 : x < w / 2 ? 220 : 20;
      p[1] = square ? 255 : 20;
      p[2] = square ? 255 : x < w / 2 ? 20 : 220;
    }
  return f;
}

const uint8_t* rgb_at(const render::DecodedVideo& v, int f, int x, int y) {
  return &v.rgb[((static_cast<size_t>(f) * v.height + y) * v.width + x) * 3];
}

}  // namespace

TEST_CASE("MP4 and GIF: the frames written are the frames decoded (count, size, colours)") {
  for (const char* name : {"clip.mp4", "clip.gif"}) {
    CAPTURE(name);
    const fs::path path = scratch(name);
    const int w = 64, h = 48, n = 12;
    {
      render::VideoWriter v(path.string(), w, h, 10.0);
      for (int k = 0; k < n; ++k) v.add(frame(w, h, k).data(), false);
      CHECK(!fs::exists(path));  // written under a temporary name until finished
      v.finish();
      CHECK(v.frames() == n);
      CHECK(v.encoder() == (std::string(name) == "clip.mp4" ? "libx264" : "giflib"));
    }
    REQUIRE(fs::exists(path));
    render::DecodedVideo d = render::read_video(path.string(), true);
    CHECK(d.frames == n);
    CHECK(d.width == w);
    CHECK(d.height == h);
    CHECK(d.codec == (std::string(name) == "clip.mp4" ? "h264" : "gif"));
    if (std::string(name) == "clip.mp4") CHECK(d.fps == doctest::Approx(10.0));
    REQUIRE(d.rgb.size() == static_cast<size_t>(n) * w * h * 3);
    // Colours survive the encoding (H.264 4:2:0 within a few levels away from edges).
    for (int f : {0, n - 1}) {
      const uint8_t* red = rgb_at(d, f, 10, 40);
      const uint8_t* blue = rgb_at(d, f, 54, 40);
      CHECK(red[0] > 180);
      CHECK(red[2] < 70);
      CHECK(blue[2] > 180);
      CHECK(blue[0] < 70);
    }
    // The white square moved: frame 0 has it at x 4..11, frame 11 at 44..51.
    CHECK(rgb_at(d, 0, 6, 8)[1] > 200);
    CHECK(rgb_at(d, n - 1, 6, 8)[1] < 80);
    CHECK(rgb_at(d, n - 1, 47, 8)[1] > 200);
  }
  fs::remove_all(scratch("").parent_path());
}

TEST_CASE("bottom-up frames (OpenGL's order) are flipped into place") {
  const fs::path path = scratch("flip.gif");
  std::vector<uint8_t> f = frame(32, 32, 0), flipped(f.size());
  for (int y = 0; y < 32; ++y)
    std::copy(f.begin() + y * 32 * 4, f.begin() + (y + 1) * 32 * 4,
              flipped.begin() + (31 - y) * 32 * 4);
  render::VideoWriter v(path.string(), 32, 32, 5.0);
  v.add(flipped.data(), true);
  v.finish();
  render::DecodedVideo d = render::read_video(path.string(), true);
  CHECK(rgb_at(d, 0, 6, 8)[1] > 200);  // the square near the top, as in the top-down frame
  CHECK(rgb_at(d, 0, 6, 24)[1] < 80);
  fs::remove_all(scratch("").parent_path());
}

TEST_CASE("bad video paths and sizes are usage errors naming the flag; nothing half-written") {
  CHECK_THROWS_WITH_AS(render::check_video("x.avi", 64, 48, 10), doctest::Contains("--video"),
                       UsageError);
  CHECK_THROWS_WITH_AS(render::check_video("x", 64, 48, 10), doctest::Contains(".mp4"), UsageError);
  CHECK_THROWS_WITH_AS(render::check_video("x.mp4", 63, 48, 10), doctest::Contains("--width"),
                       UsageError);
  CHECK_THROWS_WITH_AS(render::check_video("x.gif", 64, 48, 60), doctest::Contains("--fps"),
                       UsageError);
  CHECK_THROWS_WITH_AS(render::check_video("x.mp4", 64, 48, 0), doctest::Contains("--fps"),
                       UsageError);
  CHECK_THROWS_WITH_AS(render::check_video("/no/such/folder/x.mp4", 64, 48, 10),
                       doctest::Contains("does not exist"), UsageError);
  CHECK_NOTHROW(render::check_video("X.MP4", 64, 48, 10));
  CHECK_NOTHROW(render::check_video("x.gif", 63, 47, 50));
  // A writer dropped before finish() (an exception, Ctrl-C) leaves neither file nor temporary.
  const fs::path path = scratch("dropped.mp4");
  {
    render::VideoWriter v(path.string(), 64, 48, 10.0);
    v.add(frame(64, 48, 0).data(), false);
  }
  CHECK(fs::is_empty(path.parent_path()));
  fs::remove_all(path.parent_path());
  CHECK_THROWS_AS(render::read_video("/no/such/video.mp4"), RuntimeFailure);
}

TEST_CASE("HUD: real text at a readable size, drawn where it says, marks on and off differ") {
  const int w = 320, h = 240;
  render::HudPainter painter(h);
  CHECK(painter.pixel_size() >= 12);  // readable at 320 x 240
  std::vector<uint8_t> a(static_cast<size_t>(w) * h * 4, 200), b = a;
  render::Hud hud;
  hud.lines = {"step 12  0.03 s", "skill: open_drawer"};
  hud.banner = "SUCCESS";
  hud.marks = {{"drawer", true}, {"cover", false}};
  painter.draw(a.data(), w, h, false, hud);
  auto px = [&](const std::vector<uint8_t>& f, int x, int y) { return &f[(y * w + x) * 4]; };
  // The panel darkens the top left; the text inside it has white pixels; the far middle of the
  // frame is untouched.
  int white = 0, dark = 0;
  for (int y = 0; y < 2 * painter.line_height(); ++y)
    for (int x = 0; x < 120; ++x) {
      const uint8_t* p = px(a, x, y);
      white += p[0] > 240 && p[1] > 240 && p[2] > 240;
      dark += p[0] < 100;
    }
  CHECK(white > 50);
  CHECK(dark > 500);
  CHECK(px(a, 160, 120)[0] == 200);
  // The banner is green at the top right.
  const uint8_t* g = px(a, w - 3, 3);
  CHECK((g[1] > g[0] + 50 && g[1] > g[2] + 50));
  // Another line of text, another frame; a mark turned on, another frame.
  hud.lines[0] = "step 13  0.03 s";
  painter.draw(b.data(), w, h, false, hud);
  CHECK(a != b);
  std::vector<uint8_t> c(a.size(), 200);
  hud.lines[0] = "step 12  0.03 s";
  hud.marks[1].on = true;
  painter.draw(c.data(), w, h, false, hud);
  CHECK(c != a);
  // Bottom-up drawing is the same picture flipped.
  std::vector<uint8_t> up(a.size(), 200);
  hud.marks[1].on = false;
  painter.draw(up.data(), w, h, true, hud);
  for (int y : {5, 100, 230})
    CHECK(std::equal(px(a, 0, y), px(a, 0, y) + w * 4, px(up, 0, h - 1 - y)));
}
