// `ige bench render`: frames/s of offscreen rendering to PNG, and where the time goes.
#include <nlohmann/json.hpp>
#include <thread>

#include "apps/command.hpp"
#include "bench/render_bench.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/registry.hpp"
#include "systems/render/renderer.hpp"

namespace ige::app {
namespace {

struct Options {
  SceneFlags scene;
  int width = 640, height = 480, frames = 100, steps_per_frame = 1;
  render::PngOptions png;
  bool json = false;
};

void run(const Options& o) {
  render::check_frame_size(o.width, o.height);
  render::check_png_options(o.png);
  if (o.frames < 1)
    throw UsageError("--frames must be at least 1, got " + std::to_string(o.frames));
  if (o.steps_per_frame < 0)
    throw UsageError("--steps-per-frame must be 0 or more, got " +
                     std::to_string(o.steps_per_frame));
  Executor exec(1);
  auto env = make_env(o.scene.scene(), o.scene.args(), 1, exec);
  auto r = bench::bench_render(*env, o.width, o.height, o.frames, o.steps_per_frame, o.png);
  nlohmann::json j{{"bench", "render"},
                   {"scene", env->task().scene},
                   {"variant", env->task().variant},
                   {"width", r.width},
                   {"height", r.height},
                   {"frames", r.frames},
                   {"shapes", r.shapes},
                   {"frames_per_s", r.frames_per_s},
                   {"geometry_share", r.geometry_share},
                   {"draw_share", r.draw_share},
                   {"png_share", r.png_share},
                   {"geometry_ms", r.geometry_ms},
                   {"draw_ms", r.draw_ms},
                   {"png_ms", r.png_ms},
                   {"png_bytes", r.png_bytes},
                   {"png_level", o.png.compression_level},
                   {"png_filter", o.png.filter},
                   {"baseline_png_ms", r.baseline_png_ms},
                   {"png_speedup", r.png_speedup},
                   {"render_frames_per_s", r.render_frames_per_s},
                   {"plain_draw_ms", r.plain_draw_ms},
                   {"aa_draw_ms", r.aa_draw_ms},
                   {"aa_frames_per_s", r.aa_frames_per_s},
                   {"plain_frames_per_s", r.plain_frames_per_s},
                   {"msaa_samples", r.samples},
                   {"hud_ms", r.hud_ms},
                   {"mp4_encoder", r.mp4_encoder},
                   {"mp4_ms", r.mp4_ms},
                   {"mp4_frames_per_s", r.mp4_frames_per_s},
                   {"mp4_bytes_per_frame", r.mp4_bytes},
                   {"gif_ms", r.gif_ms},
                   {"gif_frames_per_s", r.gif_frames_per_s},
                   {"gif_bytes_per_frame", r.gif_bytes},
                   {"gl", r.gl},
                   {"hardware_threads", std::thread::hardware_concurrency()}};
  if (o.json)
    print_json_line(j.dump());
  else
    std::printf(
        "%s %dx%d: %.1f frames/s (draw %.1f%%, png %.1f%%, shapes %.1f%%; %.2f + %.2f ms), png "
        "%.0f B, libpng defaults %.2f ms (x%.2f)\n"
        "  rendering %.1f frames/s with shadows (%.2f ms a draw), %.1f with %dx MSAA too, %.1f "
        "without shadows (%.2f ms); HUD %.2f ms\n  encoding: mp4 (%s) %.1f frames/s, %.0f B a "
        "frame; gif %.1f frames/s, %.0f B "
        "a frame\n",
        env->task().scene.c_str(), r.width, r.height, r.frames_per_s, 100 * r.draw_share,
        100 * r.png_share, 100 * r.geometry_share, r.draw_ms, r.png_ms, r.png_bytes,
        r.baseline_png_ms, r.png_speedup, r.render_frames_per_s, r.draw_ms, r.aa_frames_per_s,
        r.samples, r.plain_frames_per_s, r.plain_draw_ms, r.hud_ms, r.mp4_encoder.c_str(),
        r.mp4_frames_per_s, r.mp4_bytes, r.gif_frames_per_s, r.gif_bytes);
}

BenchRegistrar reg("render", [](CLI::App& bench) {
  auto o = std::make_shared<Options>();
  auto* cmd = bench.add_subcommand(
      "render",
      "Offscreen frames/s (OSMesa draw + PNG file) of one env instance, the share of time in "
      "drawing and in PNG encoding, against PNG at libpng's defaults in the same run; beside "
      "them the draw without shadows and anti-aliasing, the HUD, and video encoding frames/s "
      "(MP4 H.264 and GIF, as ige render --video streams them).");
  o->scene.add_to(cmd);
  cmd->add_option("--width", o->width, "Frame width, 1 to 8192")->capture_default_str();
  cmd->add_option("--height", o->height, "Frame height, 1 to 8192")->capture_default_str();
  cmd->add_option("--frames", o->frames, "Timed frames")->capture_default_str();
  cmd->add_option("--steps-per-frame", o->steps_per_frame,
                  "Env steps (random actions) between frames")
      ->capture_default_str();
  cmd->add_option("--png-level", o->png.compression_level, "zlib level 0 to 9")
      ->capture_default_str();
  cmd->add_option("--png-filter", o->png.filter, "none, sub, up, paeth or all")
      ->capture_default_str();
  cmd->add_flag("--json", o->json, "One JSON row");
  cmd->callback([o] { run(*o); });
});

}  // namespace
}  // namespace ige::app
