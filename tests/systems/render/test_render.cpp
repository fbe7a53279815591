// The OSMesa renderer and the PNG writer, headless: DeepSea frames pixel by pixel, a ROMAN-like
// lab frame (synthetic geometry) that must show its shapes, and PNG files written atomically.
#include <doctest/doctest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <vector>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/deepsea/deepsea.hpp"
#include "scenes/registry.hpp"
#include "scenes/roman/perception.hpp"
#include "systems/render/png_writer.hpp"
#include "systems/render/renderer.hpp"
#include "systems/render/view.hpp"
#include "systems/vision/vision.hpp"

using namespace ige;
using render::Renderer;
using Rgb = std::array<uint8_t, 3>;
using Cat = ShapeInstance::Category;

namespace {

bool is_blue(Rgb p) {
  return p[2] > 180 && p[0] < 80 && p[1] < 120;
}
bool is_green(Rgb p) {
  return p[1] > 130 && p[0] < 80 && p[2] < 100;
}
bool is_red(Rgb p) {
  return p[0] > 180 && p[1] < 80 && p[2] < 80;
}
bool is_light(Rgb p) {
  return p[0] > 200 && p[1] > 200 && p[2] > 200;
}

deepsea::Config paper(int n) {
  deepsea::Config c;
  c.size = n;
  return c;
}

// The DeepSea frame as ige render draws it: the default view of its shapes (top-down on the grid).
void draw_deepsea(Renderer& r, const deepsea::DeepSeaEnv& env, std::vector<ShapeInstance>& shapes) {
  env.capability<SceneGeometry>()->shapes(0, shapes);
  render::View v = render::default_view(shapes, static_cast<float>(r.width()) / r.height());
  REQUIRE(v.camera.projection == Camera::Projection::kOrthographic);
  r.draw(shapes, v.camera, v.lighting);
}

// Centre pixel of cell (row, col) of an N x N grid in a W x H frame.
Rgb cell_centre(const Renderer& r, int n, int row, int col) {
  int x = static_cast<int>((col + 0.5) * r.width() / n),
      y = static_cast<int>((row + 0.5) * r.height() / n);
  return r.pixel(x, y);
}

ShapeInstance shape(ShapeKind kind, Cat cat, std::array<float, 3> size, std::array<float, 3> pos,
                    std::array<float, 3> rgb, std::array<float, 4> quat = {0, 0, 0, 1}) {
  ShapeInstance s;
  s.kind = kind;
  s.category = cat;
  for (int k = 0; k < 3; ++k) s.size[k] = size[k], s.pos[k] = pos[k], s.rgb[k] = rgb[k];
  for (int k = 0; k < 4; ++k) s.quat[k] = quat[k];
  return s;
}

// A ROMAN-like lab until the real scene's geometry is used: floor, table, an arm of capsules and
// cylinders, and objects of interest (box, sphere, cylinder vial).
std::vector<ShapeInstance> synthetic_lab(float arm_angle) {
  using K = ShapeKind;
  std::vector<ShapeInstance> v;
  v.push_back(
      shape(K::kBox, Cat::kSupport, {0.6f, 0.4f, 0.02f}, {0.5f, 0, 0.40f}, {0.55f, 0.38f, 0.2f}));
  for (float x : {0.0f, 1.0f})
    for (float y : {-0.35f, 0.35f})
      v.push_back(
          shape(K::kCylinder, Cat::kSupport, {0.02f, 0, 0.19f}, {x, y, 0.19f}, {0.4f, 0.3f, 0.2f}));
  v.push_back(
      shape(K::kCylinder, Cat::kActor, {0.08f, 0, 0.1f}, {0, 0, 0.52f}, {0.92f, 0.92f, 0.95f}));
  float c = std::cos(0.5f * arm_angle), s = std::sin(0.5f * arm_angle);
  // Upper arm tilted about y by arm_angle, forearm level.
  v.push_back(shape(K::kCapsule, Cat::kActor, {0.05f, 0, 0.2f},
                    {0.2f * std::sin(arm_angle), 0, 0.62f + 0.2f * std::cos(arm_angle)},
                    {0.92f, 0.92f, 0.95f}, {0, s, 0, c}));
  v.push_back(shape(K::kCapsule, Cat::kActor, {0.045f, 0, 0.2f},
                    {0.4f * std::sin(arm_angle) + 0.2f, 0, 0.62f + 0.4f * std::cos(arm_angle)},
                    {0.2f, 0.2f, 0.22f}, {0, 0.7071f, 0, 0.7071f}));
  v.push_back(shape(K::kBox, Cat::kTaskObject, {0.1f, 0.08f, 0.06f}, {0.7f, 0.2f, 0.48f},
                    {0.1f, 0.4f, 0.9f}));
  v.push_back(
      shape(K::kSphere, Cat::kTaskObject, {0.05f, 0, 0}, {0.8f, -0.2f, 0.47f}, {0.9f, 0.2f, 0.1f}));
  v.push_back(shape(K::kCylinder, Cat::kTaskObject, {0.015f, 0, 0.05f}, {0.6f, -0.1f, 0.47f},
                    {0.1f, 0.8f, 0.3f}));
  return v;
}

Camera lab_camera(const std::vector<ShapeInstance>& shapes, float aspect) {
  const float dir[3] = {1.2f, -1.6f, 1.0f};
  return render::frame_bounds(render::bounds_of(shapes), dir, 50.0f, aspect);
}

}  // namespace

TEST_CASE("frame sizes outside 1..8192 are usage errors naming the flag") {
  CHECK_THROWS_AS(Renderer(0, 10), UsageError);
  CHECK_THROWS_AS(Renderer(10, 8193), UsageError);
  CHECK_THROWS_WITH_AS(render::check_frame_size(0, 10), doctest::Contains("--width"), UsageError);
  CHECK_THROWS_WITH_AS(render::check_frame_size(10, -1), doctest::Contains("--height"), UsageError);
  CHECK_NOTHROW(render::check_frame_size(8192, 1));
}

TEST_CASE("OSMesa gives a core-profile context") {
  Renderer r(8, 8);
  CHECK(r.gl_description().find("Core Profile") != std::string::npos);
}

TEST_CASE("DeepSea frame: colours at every cell centre and exact cell borders") {
  Executor exec(1);
  deepsea::DeepSeaEnv env(paper(8), 1, exec);
  env.reset(0);
  Renderer r(256, 256);
  std::vector<ShapeInstance> shapes;
  draw_deepsea(r, env, shapes);
  const int n = 8;
  for (int row = 0; row < n; ++row)
    for (int col = 0; col < n; ++col) {
      CAPTURE(row);
      CAPTURE(col);
      Rgb p = cell_centre(r, n, row, col);
      if (row == 0 && col == 0)
        CHECK(is_blue(p));
      else if (row == n - 1 && col == n - 1)
        CHECK(is_green(p));
      else if (row == n - 1)
        CHECK(is_red(p));
      else
        CHECK(is_light(p));
    }
  // Cell (0, 0) covers pixels 0..31 in both directions exactly (256 / 8 = 32).
  CHECK(is_blue(r.pixel(0, 0)));
  CHECK(is_blue(r.pixel(31, 31)));
  CHECK(is_light(r.pixel(32, 31)));
  CHECK(is_light(r.pixel(31, 32)));
  // The bottom row starts at pixel row 7 * 32 = 224.
  CHECK(is_light(r.pixel(10, 223)));
  CHECK(is_red(r.pixel(10, 224)));
  CHECK(is_red(r.pixel(223, 255)));
  CHECK(is_green(r.pixel(224, 255)));

  // The agent follows the steps; on the last one it covers the goal (the frame shows the
  // terminal cell even though the env has already been reset).
  std::vector<int32_t> right{1};
  for (int t = 1; t < n; ++t) {
    env.step(right);
    draw_deepsea(r, env, shapes);
    CAPTURE(t);
    CHECK(is_blue(cell_centre(r, n, t, t)));
    CHECK(is_light(cell_centre(r, n, 0, 0)));
  }
  CHECK(env.terminated()[0] == 1);
  CHECK(is_blue(cell_centre(r, n, n - 1, n - 1)));
}

TEST_CASE("DeepSea frame of a size that does not divide the frame, and a non-square frame") {
  Executor exec(1);
  deepsea::DeepSeaEnv env(paper(7), 1, exec);
  env.reset(0);
  Renderer r(100, 60);
  r.set_background(0, 0, 0);
  std::vector<ShapeInstance> shapes;
  draw_deepsea(r, env, shapes);
  // Square cells: the grid is 60 pixels wide, centred (columns 20 to 80), the rest background.
  CHECK(r.pixel(5, 30) == Rgb{0, 0, 0});
  CHECK(r.pixel(94, 30) == Rgb{0, 0, 0});
  for (int row = 0; row < 7; ++row)
    for (int col = 0; col < 7; ++col) {
      CAPTURE(row);
      CAPTURE(col);
      // Pixel centres inside a cell's span [20 + col * H / N, 20 + (col + 1) * H / N) belong to
      // that cell.
      int x0 = static_cast<int>(std::ceil(20 + col * 60.0 / 7 - 0.5)),
          x1 = static_cast<int>(std::ceil(20 + (col + 1) * 60.0 / 7 - 0.5)) - 1;
      int y = static_cast<int>((row + 0.5) * 60 / 7);
      for (int x : {x0, x1}) {
        Rgb p = r.pixel(x, y);
        if (row == 0 && col == 0)
          CHECK(is_blue(p));
        else if (row == 6 && col == 6)
          CHECK(is_green(p));
        else if (row == 6)
          CHECK(is_red(p));
        else
          CHECK(is_light(p));
      }
    }
}

TEST_CASE("DeepSea view: grid lines between the cells and a gold ring on the goal") {
  Executor exec(1);
  deepsea::DeepSeaEnv env(paper(8), 1, exec);
  env.reset(0);
  Renderer r(256, 256);
  std::vector<ShapeInstance> shapes;
  env.capability<SceneGeometry>()->shapes(0, shapes);
  render::View v = render::default_view(shapes, 1.0f, 256);
  CHECK(v.grid_cols == 8);
  CHECK(v.grid_rows == 8);
  shapes.insert(shapes.end(), v.backdrop.begin(), v.backdrop.end());
  r.draw(shapes, v.camera, v.lighting);
  // A line at every cell border (pixel 32 k), the cell centres still light.
  auto grey = [](Rgb p) { return p[0] < 180 && p[0] > 100 && p[2] < 190; };
  CHECK(grey(r.pixel(64, 80)));
  CHECK(grey(r.pixel(80, 64)));
  CHECK(is_light(r.pixel(80, 80)));
  // The goal cell (bottom right, 224..255): gold near its edge, green at its centre.
  Rgb gold = r.pixel(230, 240);
  CHECK((gold[0] > 200 && gold[1] > 150 && gold[2] < 80));
  CHECK(is_green(r.pixel(240, 240)));
  // Cells a few pixels wide get no lines (they would hide the cells), only the goal ring.
  CHECK(render::default_view(shapes, 1.0f, 40).backdrop.size() == 4);
}

TEST_CASE("DeepSea N >= 128: the agent is drawn four cells wide") {
  Executor exec(1);
  deepsea::DeepSeaEnv big(paper(128), 1, exec);
  big.reset(0);
  std::vector<int32_t> right{1};
  for (int t = 0; t < 10; ++t) big.step(right);  // agent at (10, 10)
  Renderer r(512, 512);
  std::vector<ShapeInstance> shapes;
  draw_deepsea(r, big, shapes);
  const int n = 128;
  CHECK(is_blue(cell_centre(r, n, 10, 10)));
  CHECK(is_blue(cell_centre(r, n, 9, 9)));  // one cell away: inside the 4 x 4 agent
  CHECK(is_blue(cell_centre(r, n, 11, 11)));
  CHECK(is_light(cell_centre(r, n, 13, 10)));  // three cells away: outside
  CHECK(is_light(cell_centre(r, n, 10, 7)));

  deepsea::DeepSeaEnv small(paper(64), 1, exec);
  small.reset(0);
  for (int t = 0; t < 10; ++t) small.step(right);
  draw_deepsea(r, small, shapes);
  CHECK(is_blue(cell_centre(r, 64, 10, 10)));
  CHECK(is_light(cell_centre(r, 64, 9, 9)));  // below 128 the agent is one cell
}

TEST_CASE("a ROMAN-like lab frame is not blank and shows each category's colour") {
  Renderer r(320, 240);
  r.set_background(0.0f, 0.0f, 0.0f);
  auto shapes = synthetic_lab(0.3f);
  r.draw(shapes, lab_camera(shapes, 320.0f / 240.0f));
  size_t covered = 0, blueish = 0, reddish = 0, greenish = 0, brown = 0, whiteish = 0;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      Rgb p = r.pixel(x, y);
      if (p[0] + p[1] + p[2] > 0) ++covered;
      if (p[2] > 2 * p[0] && p[2] > p[1] + 30) ++blueish;
      if (p[0] > 2 * p[1] && p[0] > 2 * p[2] && p[0] > 100) ++reddish;
      if (p[1] > 2 * p[0] && p[1] > 2 * p[2] && p[1] > 80) ++greenish;
      if (p[0] > p[1] + 20 && p[1] > p[2] + 20 && p[0] < 200) ++brown;
      if (p[0] > 170 && p[1] > 170 && p[2] > 170) ++whiteish;
    }
  const size_t total = 320 * 240;
  // IGE_RENDER_TEST_DUMP=DIR keeps the frame for a look.
  if (const char* dump = std::getenv("IGE_RENDER_TEST_DUMP"))
    render::write_png(std::string(dump) + "/lab.png", r.rgba(), 320, 240, true);
  CHECK(covered > total / 10);  // the camera frames the workspace, so shapes fill much of it
  CHECK(brown > total / 20);    // table
  CHECK(whiteish > 100);        // robot links
  CHECK(blueish > 100);         // box
  CHECK(reddish > 50);          // sphere
  CHECK(greenish > 10);         // vial

  // The same context again with the arm moved: the frame changes; a second renderer made from
  // scratch draws the very same pixels (nothing carries over between frames).
  std::vector<uint8_t> first(r.rgba(), r.rgba() + total * 4);
  auto moved = synthetic_lab(-0.6f);
  r.draw(moved, lab_camera(shapes, 320.0f / 240.0f));
  std::vector<uint8_t> second(r.rgba(), r.rgba() + total * 4);
  CHECK(first != second);
  r.draw(shapes, lab_camera(shapes, 320.0f / 240.0f));
  CHECK(std::vector<uint8_t>(r.rgba(), r.rgba() + total * 4) == first);
}

TEST_CASE("a capsule is drawn with round ends") {
  Renderer r(64, 64);
  r.set_background(0, 0, 0);
  // A capsule along x (local z rotated onto x): radius 0.2, half length 0.5, seen from above.
  auto cap = shape(ShapeKind::kCapsule, Cat::kActor, {0.2f, 0, 0.5f}, {0, 0, 0}, {1, 1, 1},
                   {0, 0.7071068f, 0, 0.7071068f});
  std::vector<ShapeInstance> v{cap};
  r.draw(v, render::top_down(-1, -1, 1, 1));
  // x = 0.6 (past the cylinder's end at 0.5, inside the end sphere): covered; x = 0.75: not.
  auto px = [](float x) { return static_cast<int>((x + 1) * 32); };
  CHECK(r.pixel(px(0.6f), 32)[0] > 0);
  CHECK(r.pixel(px(0.0f), 32)[0] > 0);
  CHECK(r.pixel(px(0.75f), 32)[0] == 0);
  CHECK(r.pixel(px(0.0f), px(0.3f))[0] == 0);  // beyond the radius across the axis
}

TEST_CASE("PNG: round trip, rows flipped from GL order, nothing left on failure") {
  namespace fs = std::filesystem;
  fs::path dir = fs::temp_directory_path() / ("ige_test_png_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const int w = 5, h = 3;
  std::vector<uint8_t> rgba(w * h * 4);
  for (size_t i = 0; i < rgba.size(); ++i) rgba[i] = static_cast<uint8_t>(i * 7);
  for (bool bottom_up : {false, true}) {
    const std::string path = (dir / (bottom_up ? "b.png" : "t.png")).string();
    render::write_png(path, rgba.data(), w, h, bottom_up);
    std::vector<uint8_t> rgb;
    int rw = 0, rh = 0;
    render::read_png_rgb(path, rgb, rw, rh);
    REQUIRE(rw == w);
    REQUIRE(rh == h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int k = 0; k < 3; ++k) {
          int src = bottom_up ? h - 1 - y : y;
          CHECK(rgb[(y * w + x) * 3 + k] == rgba[(src * w + x) * 4 + k]);
        }
  }
  // Every level and filter writes a readable file.
  for (int level : {0, 1, 6, 9})
    for (const char* f : {"none", "sub", "up", "paeth", "all"}) {
      render::PngOptions o;
      o.compression_level = level;
      o.filter = f;
      const std::string path = (dir / "o.png").string();
      render::write_png(path, rgba.data(), w, h, false, o);
      std::vector<uint8_t> rgb;
      int rw = 0, rh = 0;
      render::read_png_rgb(path, rgb, rw, rh);
      CHECK(rgb[3] == rgba[4]);
    }
  render::PngOptions bad;
  bad.compression_level = 10;
  CHECK_THROWS_WITH_AS(render::check_png_options(bad), doctest::Contains("--png-level"),
                       UsageError);
  bad.compression_level = 1;
  bad.filter = "fast";
  CHECK_THROWS_WITH_AS(render::check_png_options(bad), doctest::Contains("--png-filter"),
                       UsageError);

  // A folder that does not exist: a clear error, and no file of either name.
  const std::string missing = (dir / "no_such_dir" / "f.png").string();
  CHECK_THROWS_WITH_AS(render::write_png(missing, rgba.data(), w, h, false),
                       doctest::Contains("no_such_dir"), RuntimeFailure);
  size_t files = 0;
  for (auto& e : fs::directory_iterator(dir)) {
    ++files;
    CHECK(e.path().extension() == ".png");  // no temporary left behind
  }
  CHECK(files == 3);
  int rw = 0, rh = 0;
  CHECK_THROWS_AS(render::read_png_rgb((dir / "none.png").string(), rgba, rw, rh), RuntimeFailure);
  fs::remove_all(dir);
}

TEST_CASE("a real ROMAN frame: the default view shows table, robot and objects, and moves") {
  Executor exec(1);
  auto env = make_env("roman", SceneArgs{{"case", "1"}}, 1, exec);
  REQUIRE(env->capability<SceneGeometry>() != nullptr);
  env->reset(0);
  std::vector<ShapeInstance> shapes;
  env->capability<SceneGeometry>()->shapes(0, shapes);
  Renderer r(320, 240);
  r.set_background(0, 0, 0);
  render::View v = render::default_view(shapes, 320.0f / 240.0f);
  r.draw(shapes, v.camera, v.lighting);
  const size_t total = 320 * 240;
  auto count = [&](auto pred) {
    size_t c = 0;
    for (int y = 0; y < 240; ++y)
      for (int x = 0; x < 320; ++x) c += pred(r.pixel(x, y)) ? 1 : 0;
    return c;
  };
  if (const char* dump = std::getenv("IGE_RENDER_TEST_DUMP"))
    render::write_png(std::string(dump) + "/roman.png", r.rgba(), 320, 240, true);
  // A pixel shows a category when its colour is that category's display colour times a light
  // level (same proportions), so the check follows the scene's own colours.
  auto shows = [&](ShapeInstance::Category cat) {
    auto it = std::find_if(shapes.begin(), shapes.end(),
                           [cat](const ShapeInstance& s) { return s.category == cat; });
    REQUIRE(it != shapes.end());
    const float* c = it->rgb;
    const float cn = c[0] + c[1] + c[2];
    return count([&](Rgb p) {
      const float pn = static_cast<float>(p[0] + p[1] + p[2]);
      if (pn < 30) return false;
      for (int k = 0; k < 3; ++k)
        if (std::abs(static_cast<float>(p[k]) / pn - c[k] / cn) > 0.01f) return false;
      return true;
    });
  };
  size_t covered = count([](Rgb p) { return p[0] + p[1] + p[2] > 0; });
  size_t table = shows(Cat::kSupport), robot = shows(Cat::kActor);
  CAPTURE(covered);
  CAPTURE(table);
  CAPTURE(robot);
  CHECK(covered > total * 3 / 10);  // the workspace fills the frame
  CHECK(table > total / 10);
  CHECK(robot > total / 100);  // the Panda's links
  std::vector<uint8_t> before(r.rgba(), r.rgba() + total * 4);
  // Two decisions of the case's skill (Button): the arm moves, so the frame changes.
  const auto& names = env->task().action_names;
  auto it = std::find_if(names.begin(), names.end(),
                         [](const std::string& n) { return n.find("utton") != std::string::npos; });
  REQUIRE(it != names.end());
  std::vector<int32_t> button{static_cast<int32_t>(it - names.begin())};
  for (int k = 0; k < 2; ++k) env->step(button);
  env->capability<SceneGeometry>()->shapes(0, shapes);
  r.draw(shapes, v.camera, v.lighting);
  size_t changed = 0;
  for (size_t i = 0; i < total * 4; ++i) changed += before[i] != r.rgba()[i];
  CHECK(changed > total / 100);
}

TEST_CASE("drawn from the vision camera, a ROMAN frame covers the pixels its id image covers") {
  // Two independent pictures of the same shapes: OpenGL rasterising our meshes, and Embree
  // casting rays at vision's. With the same pinhole they must agree on almost every pixel.
  Executor exec(1);
  auto env = make_env("roman", SceneArgs{{"case", "3"}}, 1, exec);
  env->reset(0);
  vision::VisionConfig vc;
  vc.camera = roman::robot_camera();
  vision::VisionSystem vis(*env->capability<SceneGeometry>(), 1, vc);
  vis.update(0, 1);
  const int w = vc.width, h = vc.height;
  Renderer r(w, h);
  r.set_background(0, 0, 0);
  std::vector<ShapeInstance> shapes;
  env->capability<SceneGeometry>()->shapes(0, shapes);
  r.draw(shapes, vis.camera(0));  // one camera type: the vision camera itself
  auto ids = vis.id_image(0);
  size_t agree = 0, hits = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      Rgb p = r.pixel(x, y);
      bool drawn = p[0] + p[1] + p[2] > 0;
      bool hit = ids[static_cast<size_t>(y) * w + x] != vision::VisionSystem::kNoObject;
      agree += drawn == hit;
      hits += hit;
    }
  const size_t total = static_cast<size_t>(w) * h;
  CAPTURE(agree);
  CAPTURE(hits);
  CHECK(hits > total / 4);
  CHECK(agree > total * 99 / 100);  // measured: every pixel agrees
}

TEST_CASE("shadows: a box over a floor darkens the floor under it; MSAA smooths its edges") {
  using K = ShapeKind;
  // A wide grey floor and a red box 0.3 m above it, the key light straight from above.
  std::vector<ShapeInstance> v{
      shape(K::kBox, Cat::kScenery, {1.0f, 1.0f, 0.01f}, {0, 0, 0}, {0.7f, 0.7f, 0.7f}),
      shape(K::kBox, Cat::kTaskObject, {0.1f, 0.1f, 0.05f}, {0.3f, 0, 0.3f}, {0.9f, 0.1f, 0.1f})};
  Camera cam = render::top_down(-1, -1, 1, 1, 3.0f);
  render::Lighting light;
  light.key_dir[0] = 0, light.key_dir[1] = 0, light.key_dir[2] = 1;
  light.specular = 0;
  Renderer r(64, 64);
  // The floor at x = -0.3 (no box above it) and, under the box, hidden from the camera by the
  // box itself: look at the floor just off the box's edge with a slanted light instead.
  light.key_dir[0] = 0.6f;  // the light leans to +x: the shadow falls towards -x
  light.shadows = false;
  r.draw(v, cam, light);
  auto px = [](float x) { return static_cast<int>((x + 1) * 32); };
  const Rgb lit_off = r.pixel(px(0.05f), 32), free_off = r.pixel(px(-0.6f), 32);
  light.shadows = true;
  r.draw(v, cam, light);
  const Rgb lit_on = r.pixel(px(0.05f), 32), free_on = r.pixel(px(-0.6f), 32);
  CAPTURE(lit_off);
  CAPTURE(lit_on);
  // x = 0.05: the floor where the box's shadow falls (box 0.2..0.4, 0.3 m up, light slope 0.6 /
  // 0.8: shifted 0.2 m to -x, so 0.0..0.2). Darker with shadows; the free floor unchanged.
  CHECK(lit_on[0] + 40 < lit_off[0]);
  CHECK(free_on == free_off);
  CHECK(r.pixel(px(0.3f), 32)[0] > 150);  // the box itself is lit (no self-shadow)

  // MSAA: along the box's slanted silhouette, pixels between the box's red and the floor's grey.
  const float q = std::sin(0.3f);
  v[1].quat[2] = q, v[1].quat[3] = std::cos(0.3f);  // turned 0.6 rad about z
  auto mixed = [&](bool aa) {
    light.antialias = aa;
    light.shadows = false;
    r.draw(v, cam, light);
    int n = 0;
    for (int y = 0; y < 64; ++y)
      for (int x = 32; x < 64; ++x) {
        Rgb p = r.pixel(x, y);
        // neither the floor's grey (r == g) nor the box's red (g small)
        if (p[0] > p[1] + 20 && p[1] > 40) ++n;
      }
    return n;
  };
  const int hard = mixed(false), smooth = mixed(true);
  CAPTURE(hard);
  CAPTURE(smooth);
  CHECK(r.samples() == 4);
  CHECK(smooth > hard + 10);
}

TEST_CASE("ROMAN's Panda is drawn with more and rounder shapes than its collision model") {
  Executor exec(1);
  auto env = make_env("roman", SceneArgs{{"case", "1"}}, 1, exec);
  env->reset(0);
  std::vector<ShapeInstance> coll, vis;
  env->capability<SceneGeometry>()->shapes(0, coll);
  env->capability<SceneGeometry>()->visual_shapes(0, vis);
  auto robot = [](const std::vector<ShapeInstance>& s, ShapeKind k) {
    return std::count_if(s.begin(), s.end(), [k](const ShapeInstance& x) {
      return x.category == Cat::kActor && x.kind == k;
    });
  };
  CHECK(robot(coll, ShapeKind::kCapsule) == 0);
  CHECK(robot(vis, ShapeKind::kCapsule) >= 10);
  // Everything else is the same shapes in the same places.
  auto others = [](const std::vector<ShapeInstance>& s) {
    std::vector<std::array<float, 3>> p;
    for (const auto& x : s)
      if (x.category != Cat::kActor) p.push_back({x.pos[0], x.pos[1], x.pos[2]});
    return p;
  };
  CHECK(others(coll) == others(vis));
  // The visual arm stays within 8 cm of the collision arm's bounds.
  const Cat actor[] = {Cat::kActor};
  render::Bounds bc = render::bounds_of(coll, actor), bv = render::bounds_of(vis, actor);
  for (int k = 0; k < 3; ++k) {
    CHECK(std::abs(bc.lo[k] - bv.lo[k]) < 0.08f);
    CHECK(std::abs(bc.hi[k] - bv.hi[k]) < 0.08f);
  }
}
