#include "bench/render_bench.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "systems/render/camera.hpp"
#include "systems/render/renderer.hpp"

namespace ige::bench {

RenderBenchResult bench_render(VecEnv& env, int width, int height, int frames, int steps_per_frame,
                               const render::PngOptions& png, uint64_t seed) {
  namespace fs = std::filesystem;
  using Clock = std::chrono::steady_clock;
  auto secs = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  const SceneGeometry* geometry = env.geometry();
  if (!geometry) throw UsageError("--scene " + env.task().scene + " has no geometry to draw");
  render::check_png_options(png);
  render::Renderer renderer(width, height);
  const fs::path dir =
      fs::temp_directory_path() / ("ige_bench_render_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);

  RenderBenchResult r;
  r.width = width, r.height = height, r.frames = frames, r.gl = renderer.gl_description();
  env.reset(seed);
  Pcg32 rng = Pcg32::from(seed, 0x62656e6368ULL);
  std::vector<ShapeInstance> shapes;
  geometry->shapes(0, shapes);
  r.shapes = static_cast<int>(shapes.size());
  const render::View view =
      render::default_view(shapes, static_cast<float>(width) / static_cast<float>(height));
  render::PngOptions baseline;
  baseline.compression_level = 6;
  baseline.filter = "all";

  double t_geom = 0, t_draw = 0, t_png = 0, t_base = 0, bytes = 0;
  std::vector<int32_t> action(1);
  // One untimed frame first: llvmpipe compiles its shaders on the first draw.
  renderer.draw(shapes, view.camera, view.lighting);
  for (int f = 0; f < frames; ++f) {
    for (int s = 0; s < steps_per_frame; ++s) {
      action[0] = static_cast<int32_t>(rng.below(static_cast<uint32_t>(env.action_space().n)));
      env.step(action);
    }
    // snprintf, not "f" + std::to_string(f): GCC 12 warns -Wrestrict on that (GCC bug 105329).
    char name[32];
    std::snprintf(name, sizeof name, "f%d.png", f);
    const std::string path = (dir / name).string();
    auto t0 = Clock::now();
    geometry->shapes(0, shapes);
    shapes.insert(shapes.end(), view.floor.begin(), view.floor.end());  // as `ige render` draws
    auto t1 = Clock::now();
    renderer.draw(shapes, view.camera, view.lighting);
    auto t2 = Clock::now();
    render::write_png(path, renderer.rgba(), width, height, true, png);
    auto t3 = Clock::now();
    render::write_png(path + ".base.png", renderer.rgba(), width, height, true, baseline);
    auto t4 = Clock::now();
    t_geom += secs(t0, t1), t_draw += secs(t1, t2), t_png += secs(t2, t3), t_base += secs(t3, t4);
    bytes += static_cast<double>(fs::file_size(path));
    // Keep the folder small: only the frame just written is needed.
    fs::remove(path);
    fs::remove(path + ".base.png");
  }
  fs::remove_all(dir);
  const double total = t_geom + t_draw + t_png;
  r.frames_per_s = frames / total;
  r.geometry_share = t_geom / total, r.draw_share = t_draw / total, r.png_share = t_png / total;
  r.geometry_ms = 1e3 * t_geom / frames, r.draw_ms = 1e3 * t_draw / frames;
  r.png_ms = 1e3 * t_png / frames, r.baseline_png_ms = 1e3 * t_base / frames;
  r.png_speedup = t_base / t_png;
  r.png_bytes = bytes / frames;
  return r;
}

}  // namespace ige::bench
