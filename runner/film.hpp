#pragma once
/// Filming episodes: one env instance played by a policy, drawn offscreen (systems/render) with
/// an optional HUD, frame by frame to a sink (PNG files, a video, both). `ige render` and
/// `ige train --video-every` share it.
///
/// Frames are counted on the scene's clock: env steps for DeepSea, physics steps for ROMAN. In
/// ROMAN a frame can come at any physics step: the film watches inside a decision through the
/// schedule's substep observer (engine/schedule.hpp), which only reads, so the env's numbers are
/// those of an unfilmed run (same decisions, same physics).
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/vecenv.hpp"
#include "scenes/scene_args.hpp"
#include "systems/render/hud.hpp"
#include "systems/render/renderer.hpp"
#include "systems/render/view.hpp"

namespace ige::run {

struct FilmSpec {
  int width = 640, height = 480;
  /// default, front, side, top (render::preset_view) or robot (ROMAN's own vision camera).
  std::string camera = "default";
  bool eye_given = false, target_given = false;
  float eye[3] = {0, 0, 0}, target[3] = {0, 0, 0};
  float fov = 0;  ///< vertical field of view in degrees; 0: the view's own
  bool hud = true;
  bool antialias = false;  ///< 4x MSAA (render::Lighting::antialias)
  bool shadows = true;     ///< the key light's shadows (3-D scenes)
  /// A frame every `every` clock steps (ROMAN: physics steps, any N >= 1); 0: every env step. The
  /// first frame (the start state) and the last (the state the episode ended in) always.
  int every = 0;
  /// Hand each frame's collision shapes (SceneGeometry::shapes, the state the frame shows) to the
  /// sink as FilmFrame::shapes; off: not gathered.
  bool shapes = false;
};

/// One frame handed to the sink: RGBA8 rows bottom-up (OpenGL's order).
struct FilmFrame {
  const uint8_t* rgba = nullptr;
  int width = 0, height = 0;
  int episode = 0;
  int64_t clock =
      0;  ///< the scene's clock in this episode (DeepSea env steps, ROMAN physics steps)
  bool last = false;  ///< the episode's last frame
  /// With FilmSpec::shapes: env 0's shapes in the state this frame shows (for the last frame of a
  /// ROMAN episode, the state before the env's automatic reset); else null.
  const std::vector<ShapeInstance>* shapes = nullptr;
};

struct FilmedEpisode {
  int frames = 0;
  int64_t steps = 0;  ///< env steps (ROMAN: decisions)
  int64_t clock = 0;
  double episode_return = 0;
  bool success = false;
};

class Film {
 public:
  /// Films env 0 of `env` (one env instance; it must outlive the film). Throws UsageError for
  /// flags the env cannot take (a size, a camera, --every); the camera is placed on env 0's state
  /// now (reset it first).
  Film(VecEnv& env, const FilmSpec& spec);
  ~Film();
  Film(const Film&) = delete;
  Film& operator=(const Film&) = delete;

  /// Plays one episode from env->reset(reset_seed), actions from `act` (called once per env
  /// step, after the env's observation is current), every frame to `sink`.
  FilmedEpisode play(int episode, uint64_t reset_seed, const std::function<int32_t()>& act,
                     const std::function<void(const FilmFrame&)>& sink);

  /// Clock steps per env step (ROMAN: --decision-steps; else 1) and the clock's seconds per step
  /// (ROMAN: 1 / physics rate; DeepSea: 0, it has no time).
  int clock_per_step() const;
  double seconds_per_clock() const;
  /// The frame rate that plays the episode in real time (ROMAN), or a few steps per second.
  double real_time_fps() const;
  /// What was drawn from, for the command's report ("default camera", "robot camera 160x120").
  std::string describe() const;
  /// The shapes of the last frame drawn (scene shapes only, for the vision debug view) and the
  /// renderer's frame without HUD is not kept: the sink sees the finished frame.
  const std::vector<ShapeInstance>& scene_shapes() const;
  const render::View& view() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// `ige train --video-every K`: one greedy episode of the checkpoint in run folder `dir` (its
/// policy.json as just saved) on a fresh one-env instance of `scene` / `args`, reset with `seed`,
/// filmed with the HUD at 320 x 240 into `path` (.mp4 or .gif; ROMAN a frame every 100 physics
/// steps, in real time). The training's own envs are not touched. Returns the frames written.
int film_checkpoint(const std::string& dir, const std::string& scene, const SceneArgs& args,
                    const std::string& path, uint64_t seed);

}  // namespace ige::run
