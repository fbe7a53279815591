#pragma once
/// Rendering throughput: frames of one env instance drawn offscreen (OSMesa, llvmpipe) and
/// written as PNG files, the time split into fetching the shapes, drawing and PNG encoding. The
/// baseline twin in the same run writes the same frames with libpng's own defaults (zlib level 6,
/// adaptive filters), so `png_speedup` shows what the chosen PNG settings buy. Beside them, per
/// frame: the same frame drawn with 4x MSAA (`aa_draw_ms`) and without shadows (`plain_draw_ms`),
/// the HUD painted over it, and the frame encoded into an MP4 (H.264) and a GIF, each streamed to
/// its encoder as `ige render --video` does.
#include <cstdint>
#include <string>

#include "engine/vecenv.hpp"
#include "systems/render/png_writer.hpp"

namespace ige::bench {

struct RenderBenchResult {
  int width = 0, height = 0, frames = 0;
  double frames_per_s = 0;  ///< shapes + draw + PNG, per frame (env stepping not counted)
  double geometry_share = 0, draw_share = 0, png_share = 0;  ///< of the per-frame time, sum 1
  double draw_ms = 0, png_ms = 0, geometry_ms = 0;           ///< per frame
  double png_bytes = 0;                                      ///< mean file size
  double baseline_png_ms = 0, png_speedup = 0;               ///< libpng defaults; baseline / ours
  double render_frames_per_s = 0;  ///< shapes + draw only (shadows, as ige render draws)
  double aa_draw_ms = 0, aa_frames_per_s = 0;  ///< the same with 4x MSAA (ige render --aa true)
  double plain_draw_ms = 0;                    ///< the same frame without shadows and anti-aliasing
  double plain_frames_per_s = 0;               ///< shapes + plain draw
  double hud_ms = 0;                           ///< painting the HUD
  double mp4_ms = 0, gif_ms = 0;  ///< encoding one frame (H.264 via libavcodec; GIF via giflib)
  double mp4_frames_per_s = 0, gif_frames_per_s = 0;  ///< encoding alone
  double mp4_bytes = 0, gif_bytes = 0;                ///< per frame, of the finished files
  std::string mp4_encoder;                            ///< e.g. libx264
  int samples = 0;                                    ///< MSAA samples (-1: none)
  int shapes = 0;                                     ///< shapes in the first frame
  std::string gl;                                     ///< what OSMesa gave
};

/// Renders `frames` frames of env 0 of `env` (reset with `seed`, stepped with random actions
/// between frames, `steps_per_frame` steps each) at `width` x `height`, PNGs into a temporary
/// folder that is removed afterwards.
RenderBenchResult bench_render(VecEnv& env, int width, int height, int frames, int steps_per_frame,
                               const render::PngOptions& png, uint64_t seed = 0);

}  // namespace ige::bench
