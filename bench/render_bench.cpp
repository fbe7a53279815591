#include "bench/render_bench.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "systems/render/hud.hpp"
#include "systems/render/renderer.hpp"
#include "systems/render/video.hpp"
#include "systems/render/view.hpp"

namespace ige::bench {

RenderBenchResult bench_render(VecEnv& env, int width, int height, int frames, int steps_per_frame,
                               const render::PngOptions& png, uint64_t seed) {
  namespace fs = std::filesystem;
  using Clock = std::chrono::steady_clock;
  auto secs = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  const SceneGeometry* geometry = &require<SceneGeometry>(env, "the render bench");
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
  geometry->visual_shapes(0, shapes);
  r.shapes = static_cast<int>(shapes.size());
  const render::View view =
      render::default_view(shapes, static_cast<float>(width) / static_cast<float>(height), height);
  render::Lighting plain = view.lighting;
  plain.shadows = false;
  plain.antialias = false;
  render::Lighting aa = view.lighting;
  if (view.grid_cols == 0) aa.antialias = true;  // grid worlds are drawn without (exact cells)
  render::Renderer plain_renderer(width, height), aa_renderer(width, height);
  render::HudPainter hud(height);
  render::Hud hud_text;
  hud_text.lines = {"ROMAN case 3  2.50 s  step 1000", "skill: open_drawer",
                    "reward +0.00  return 1.00"};
  for (const char* l : {"drawer", "cover", "door", "rack", "vial", "conveyor", "button"})
    hud_text.marks.push_back(render::HudMark{l, l[0] == 'd'});
  // The encoders need an even size (MP4) and a rate (any: the time per frame does not depend on
  // it); odd sizes time the GIF only.
  const bool mp4 = width % 2 == 0 && height % 2 == 0;
  std::unique_ptr<render::VideoWriter> mp4_writer, gif_writer;
  if (mp4)
    mp4_writer =
        std::make_unique<render::VideoWriter>((dir / "v.mp4").string(), width, height, 30.0);
  gif_writer = std::make_unique<render::VideoWriter>((dir / "v.gif").string(), width, height, 25.0);
  r.mp4_encoder = mp4 ? mp4_writer->encoder() : "";
  std::vector<uint8_t> with_hud(static_cast<size_t>(width) * height * 4);
  render::PngOptions baseline;
  baseline.compression_level = 6;
  baseline.filter = "all";

  double t_geom = 0, t_draw = 0, t_png = 0, t_base = 0, bytes = 0, t_plain = 0, t_hud = 0,
         t_mp4 = 0, t_gif = 0, t_aa = 0;
  std::vector<int32_t> action(1);
  // One untimed frame first: llvmpipe compiles its shaders on the first draw.
  renderer.draw(shapes, view.camera, view.lighting);
  plain_renderer.draw(shapes, view.camera, plain);
  aa_renderer.draw(shapes, view.camera, aa);
  r.samples = aa_renderer.samples();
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
    geometry->visual_shapes(0, shapes);
    shapes.insert(shapes.end(), view.backdrop.begin(), view.backdrop.end());  // as ige render draws
    auto t1 = Clock::now();
    renderer.draw(shapes, view.camera, view.lighting);
    auto t2 = Clock::now();
    render::write_png(path, renderer.rgba(), width, height, true, png);
    auto t3 = Clock::now();
    render::write_png(path + ".base.png", renderer.rgba(), width, height, true, baseline);
    auto t4 = Clock::now();
    t_geom += secs(t0, t1), t_draw += secs(t1, t2), t_png += secs(t2, t3), t_base += secs(t3, t4);
    auto t5 = Clock::now();
    plain_renderer.draw(shapes, view.camera, plain);
    auto t5b = Clock::now();
    aa_renderer.draw(shapes, view.camera, aa);
    auto t6 = Clock::now();
    t_plain += secs(t5, t5b), t_aa += secs(t5b, t6);
    std::copy(renderer.rgba(), renderer.rgba() + with_hud.size(), with_hud.begin());
    hud.draw(with_hud.data(), width, height, true, hud_text);
    auto t7 = Clock::now();
    if (mp4_writer) mp4_writer->add(with_hud.data(), true);
    auto t8 = Clock::now();
    gif_writer->add(with_hud.data(), true);
    auto t9 = Clock::now();
    t_hud += secs(t6, t7), t_mp4 += secs(t7, t8), t_gif += secs(t8, t9);
    bytes += static_cast<double>(fs::file_size(path));
    // Keep the folder small: only the frame just written is needed.
    fs::remove(path);
    fs::remove(path + ".base.png");
  }
  // Finishing flushes the encoders' delayed frames (x264 keeps a look-ahead): part of encoding.
  auto tf0 = Clock::now();
  if (mp4_writer) mp4_writer->finish();
  auto tf1 = Clock::now();
  gif_writer->finish();
  auto tf2 = Clock::now();
  t_mp4 += secs(tf0, tf1), t_gif += secs(tf1, tf2);
  if (mp4_writer) r.mp4_bytes = static_cast<double>(fs::file_size(dir / "v.mp4")) / frames;
  r.gif_bytes = static_cast<double>(fs::file_size(dir / "v.gif")) / frames;
  fs::remove_all(dir);
  r.render_frames_per_s = frames / (t_geom + t_draw);
  r.plain_draw_ms = 1e3 * t_plain / frames;
  r.aa_draw_ms = 1e3 * t_aa / frames;
  r.aa_frames_per_s = frames / (t_geom + t_aa);
  r.plain_frames_per_s = frames / (t_geom + t_plain);
  r.hud_ms = 1e3 * t_hud / frames;
  if (mp4_writer) r.mp4_ms = 1e3 * t_mp4 / frames, r.mp4_frames_per_s = frames / t_mp4;
  r.gif_ms = 1e3 * t_gif / frames, r.gif_frames_per_s = frames / t_gif;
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
