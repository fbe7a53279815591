// `ige render`: plays episodes of one env instance and films them (runner/film.hpp) into PNG
// frames and / or a video (systems/render/video.hpp), then says where the frames went.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "apps/command.hpp"
#include "engine/durable_file.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "runner/evaluation.hpp"
#include "runner/film.hpp"
#include "runner/progress.hpp"
#include "scenes/registry.hpp"
#include "systems/render/png_writer.hpp"
#include "systems/render/renderer.hpp"
#include "systems/render/video.hpp"
#include "systems/render/view.hpp"
#include "systems/vision/vision.hpp"
#include "trainers/checkpoint.hpp"

namespace ige::app {
using namespace ige::run;  // evaluation: runner/evaluation.hpp
namespace {

struct RenderOptions {
  SceneFlags scene;
  std::string policy = "random";
  std::string checkpoint;
  int episodes = 1;
  int width = 640, height = 480;
  int every = 0;
  CLI::Option* every_opt = nullptr;  // unset: a frame every env step
  std::string out, video, poses;
  double fps = 0, speed = 1;
  std::string hud = "auto";
  bool aa = false, shadows = true;
  std::string camera = "default";
  uint64_t seed = 0;
  double epsilon = 0;
  std::string camera_pos, camera_target;
  float fov = 0;
  render::PngOptions png;
  bool vision_debug = false, quiet = false;
};

// "x,y,z" -> three floats, or a UsageError naming the flag.
void parse_vec3(const std::string& flag, const std::string& text, float out[3]) {
  std::istringstream in(text);
  char c1 = 0, c2 = 0;
  std::string rest;
  if (!(in >> out[0] >> c1 >> out[1] >> c2 >> out[2]) || c1 != ',' || c2 != ',' || (in >> rest))
    throw UsageError(flag + ": expected three comma-separated numbers x,y,z, got '" + text + "'");
}

std::string frame_name(int episode, int64_t t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "ep%03d_t%06lld.png", episode, static_cast<long long>(t));
  return buf;
}

std::string flags_text(const SceneArgs& args) {
  std::string s;
  for (const auto& [k, v] : args) s += (s.empty() ? "--" : " --") + k + " " + v;
  return s.empty() ? "(the scene's defaults)" : s;
}

void run_render(const RenderOptions& o) {
  namespace fs = std::filesystem;
  // Every flag is checked before anything is made or written.
  render::check_frame_size(o.width, o.height);
  render::check_png_options(o.png);
  if (o.episodes < 1 || o.episodes > 999)
    throw UsageError("--episodes must be 1 to 999, got " + std::to_string(o.episodes));
  const bool every_given = o.every_opt && o.every_opt->count() > 0;
  if (every_given && o.every < 1)
    throw UsageError("--every must be at least 1, got " + std::to_string(o.every));
  if (o.policy != "random" && o.policy != "oracle" && o.policy != "checkpoint")
    throw UsageError("--policy: unknown policy '" + o.policy +
                     "'; allowed: random, oracle, checkpoint");
  check_epsilon(o.epsilon, o.policy == "oracle");
  if (o.policy == "checkpoint" && o.checkpoint.empty())
    throw UsageError("--policy checkpoint needs --checkpoint DIR (a run folder of ige train)");
  if (o.policy != "checkpoint" && !o.checkpoint.empty())
    throw UsageError("--checkpoint is only used with --policy checkpoint");
  if (o.out.empty() && o.video.empty() && o.poses.empty())
    throw UsageError(
        "--out DIR (PNG frames), --video FILE.mp4|FILE.gif or --poses FILE.csv: give at least one");
  if (!o.poses.empty() && fs::path(o.poses).extension() != ".csv")
    throw UsageError("--poses: the file must end in .csv, got '" + o.poses + "'");
  if (!o.poses.empty() && fs::is_directory(o.poses))
    throw UsageError("--poses: '" + o.poses + "' is a folder; give a file name ending in .csv");
  if (!o.poses.empty()) {
    const fs::path dir = fs::path(o.poses).parent_path();
    if (!dir.empty() && !fs::is_directory(dir))
      throw UsageError("--poses: folder '" + dir.string() +
                       "' does not exist; create it or give a file in an existing folder");
  }
  bool hud = !o.video.empty();
  if (o.hud == "true" || o.hud == "1")
    hud = true;
  else if (o.hud == "false" || o.hud == "0")
    hud = false;
  else if (o.hud != "auto")
    throw UsageError("--hud must be true or false, got '" + o.hud + "'");
  if (!(o.speed > 0) || o.speed > 1000)
    throw UsageError("--speed must be above 0 and at most 1000, got " + std::to_string(o.speed));
  if (o.fps < 0) throw UsageError("--fps must be above 0, got " + std::to_string(o.fps));
  if (!o.video.empty()) {
    render::video_format(o.video);  // the extension first: it names what to change
    render::check_video(o.video, o.width, o.height, o.fps > 0 ? o.fps : 10.0);
  }
  run::FilmSpec fs_spec;
  fs_spec.width = o.width, fs_spec.height = o.height;
  fs_spec.camera = o.camera;
  fs_spec.fov = o.fov;
  fs_spec.hud = hud;
  fs_spec.antialias = o.aa;
  fs_spec.shadows = o.shadows;
  fs_spec.every = every_given ? o.every : 0;
  fs_spec.shapes = !o.poses.empty();
  if (!o.camera_pos.empty()) parse_vec3("--camera-pos", o.camera_pos, fs_spec.eye);
  if (!o.camera_target.empty()) parse_vec3("--camera-target", o.camera_target, fs_spec.target);
  fs_spec.eye_given = !o.camera_pos.empty();
  fs_spec.target_given = !o.camera_target.empty();

  // A checkpoint is filmed on its own scene and scene flags (DIR/config.json, as `ige eval`
  // reads them), which given flags override.
  std::string scene = o.scene.scene();
  SceneArgs args = o.scene.args();
  std::string run_note;
  if (o.policy == "checkpoint") {
    TrainedRun run = load_run(o.checkpoint);
    args = run_scene_args(run, o.scene.scene_given() ? o.scene.scene() : "", args);
    scene = run.scene;
    run_note = "ige render: scene " + scene + " with the run's flags from " +
               (fs::path(o.checkpoint) / "config.json").string() + ": " + flags_text(args);
  }
  Executor exec(1);
  auto env = make_env(scene, args, 1, exec);
  const SceneGeometry* geometry = &require<SceneGeometry>(*env, "ige render");
  EnvZeroPolicy policy(o.policy, *env, o.seed, o.checkpoint, o.epsilon);
  const SceneInfo& info = scene_info(scene);
  if (o.vision_debug && !info.vision)
    throw UsageError("--vision-debug: --scene " + scene + " has no vision camera");
  const vision::VisionSystem* env_vision = info.vision ? info.vision(*env) : nullptr;
  if (o.vision_debug && !env_vision)
    throw UsageError(
        "--vision-debug: this env's perception is truth (no camera); give --perception camera");
  // The arm model a checkpoint is filmed in, for a scene that describes one (ROMAN).
  if (o.policy == "checkpoint" && info.run_fields && info.run_fields(*env).contains("arm"))
    run_note += " (arm model: " + info.run_field(*env, "arm").get<std::string>() + ")";

  // The camera is fixed for the whole run: placed on the start state of the first episode.
  env->reset(o.seed);
  run::Film film(*env, fs_spec);
  const double fps =
      o.fps > 0 ? o.fps : film.real_time_fps() * (film.seconds_per_clock() > 0 ? o.speed : 1.0);
  if (!o.video.empty()) {
    try {
      render::check_video(o.video, o.width, o.height, fps);
    } catch (const UsageError& e) {
      if (o.fps > 0) throw;
      throw UsageError(std::string(e.what()) + " (the default rate: real time, one frame per " +
                       "--every physics steps; give --fps or --speed)");
    }
  }

  std::error_code ec;
  if (!o.out.empty()) {
    fs::create_directories(o.out, ec);
    if (ec || !fs::is_directory(o.out))
      throw UsageError("--out: cannot create folder '" + o.out + "'" +
                       (ec ? ": " + ec.message() : ": a file of that name exists"));
  }

  // --vision-debug: what the robot's ray-cast camera sees, as the env's own camera is set up (its
  // size, its tracked objects, its pose), over the scene's collision shapes (what vision sees),
  // drawn from that camera, and its object-id image, into OUT/vision/.
  std::unique_ptr<vision::VisionSystem> vis;
  std::unique_ptr<render::Renderer> vis_renderer;
  std::vector<uint8_t> id_rgba;
  std::vector<ShapeInstance> vis_shapes;
  const fs::path vis_dir = fs::path(o.out.empty() ? "." : o.out) / "vision";
  if (o.vision_debug) {
    if (o.out.empty()) throw UsageError("--vision-debug writes PNGs: give --out DIR");
    vision::VisionConfig vc = env_vision->config();
    vc.store_images = true;
    vc.tracked_pixels_only = false;  // the whole image, not only the tracked objects' pixels
    vis = std::make_unique<vision::VisionSystem>(*geometry, 1, vc);
    vis_renderer = std::make_unique<render::Renderer>(vc.width, vc.height);
    fs::create_directories(vis_dir, ec);
    if (ec)
      throw UsageError("--out: cannot create folder '" + vis_dir.string() + "': " + ec.message());
  }

  std::unique_ptr<render::VideoWriter> video;
  if (!o.video.empty())
    video = std::make_unique<render::VideoWriter>(o.video, o.width, o.height, fps);
  if (!run_note.empty()) std::printf("%s\n", run_note.c_str());

  int frames = 0;
  std::string first, last;
  // --poses: every moving shape's pose in every frame (the film hands over the state it drew),
  // written once at the end, durably.
  std::string poses_csv = "episode,clock,object,shape,x,y,z,qx,qy,qz,qw\n";
  const std::vector<std::string> object_names = geometry->object_names();
  int64_t pose_rows = 0;
  auto sink = [&](const run::FilmFrame& f) {
    const std::string name = frame_name(f.episode, f.clock);
    if (f.shapes) {
      char row[320];
      for (size_t i = 0; i < f.shapes->size(); ++i) {
        const ShapeInstance& sh = (*f.shapes)[i];
        if (!sh.dynamic) continue;
        const std::string& obj =
            sh.object < object_names.size() ? object_names[sh.object] : std::to_string(sh.object);
        auto v = [](float x) { return static_cast<double>(x) + 0.0; };  // -0 printed as 0
        std::snprintf(row, sizeof row, "%d,%lld,%s,%zu,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n",
                      f.episode, static_cast<long long>(f.clock), obj.c_str(), i, v(sh.pos[0]),
                      v(sh.pos[1]), v(sh.pos[2]), v(sh.quat[0]), v(sh.quat[1]), v(sh.quat[2]),
                      v(sh.quat[3]));
        poses_csv += row;
        ++pose_rows;
      }
    }
    if (!o.out.empty())
      render::write_png((fs::path(o.out) / name).string(), f.rgba, f.width, f.height,
                        /*bottom_up=*/true, o.png);
    if (video) video->add(f.rgba, /*bottom_up=*/true);
    if (vis) {
      // The state is the frame's, except for a ROMAN episode's last frame (the env has been
      // reset by then): the vision view of that one shows the next start.
      geometry->shapes(0, vis_shapes);
      vis->set_camera(0, env_vision->camera(0));
      vis->update_env(0);
      // One camera type: the renderer draws through the vision camera itself, so the two images
      // line up pixel for pixel.
      vis_renderer->draw(vis_shapes, vis->camera(0), film.view().lighting);
      const std::string stem = name.substr(0, name.size() - 4);
      const int vw = vis->config().width, vh = vis->config().height;
      render::write_png((vis_dir / (stem + "_view.png")).string(), vis_renderer->rgba(), vw, vh,
                        /*bottom_up=*/true, o.png);
      vision::colour_ids(vis->id_image(0), id_rgba);
      render::write_png((vis_dir / (stem + "_ids.png")).string(), id_rgba.data(), vw, vh,
                        /*bottom_up=*/false, o.png);
    }
    if (frames++ == 0) first = name;
    last = name;
  };

  // Progress in env steps, each episode counted at the task's longest until it ends.
  const int64_t longest = std::max<int64_t>(1, env->task().max_episode_steps);
  run::TerminalProgress bar(!o.quiet, "render ");
  int successes = 0;
  for (int ep = 0; ep < o.episodes; ++ep) {
    // Each episode starts from a reset of its own (seeded as `ige eval` seeds its rounds, so
    // episode 0 is eval's first); the policy's random stream runs on.
    int64_t t = 0;
    auto act = [&]() {
      bar.update(ep * longest + std::min<int64_t>(t++, longest - 1), o.episodes * longest);
      return policy.act();
    };
    run::FilmedEpisode e =
        film.play(ep, o.seed + static_cast<uint64_t>(ep) * 1000003ull, act, sink);
    successes += e.success ? 1 : 0;
    bar.update((ep + 1) * longest, o.episodes * longest);
  }
  bar.close();
  if (video) video->finish();
  if (!o.poses.empty()) write_file_durably(o.poses, poses_csv);
  const std::string what = std::to_string(frames) + " frames of " + std::to_string(o.episodes) +
                           " episode" + (o.episodes == 1 ? "" : "s") + " (" + env->task().scene +
                           ", " + std::to_string(o.width) + "x" + std::to_string(o.height) + ", " +
                           film.describe() + ", " + std::to_string(successes) + " succeeded)";
  if (!o.out.empty())
    std::printf("ige render: %s written to %s (%s .. %s)\n", what.c_str(),
                fs::absolute(o.out).lexically_normal().string().c_str(), first.c_str(),
                last.c_str());
  if (video)
    std::printf("ige render: %s%s in %s (%s, %.3g frames/s)\n", o.out.empty() ? what.c_str() : "",
                o.out.empty() ? "" : "the same frames",
                fs::absolute(o.video).lexically_normal().string().c_str(), video->encoder().c_str(),
                fps);
  if (!o.poses.empty())
    std::printf("ige render: %lld poses of the moving shapes in %s\n",
                static_cast<long long>(pose_rows),
                fs::absolute(o.poses).lexically_normal().string().c_str());
  if (vis)
    std::printf("ige render: the vision camera's view and object-id image of each frame in %s\n",
                fs::absolute(vis_dir).lexically_normal().string().c_str());
}

CommandRegistrar reg("render", [](CLI::App& app) {
  auto o = std::make_shared<RenderOptions>();
  auto* cmd = app.add_subcommand(
      "render",
      "Play episodes of one env instance and film them, drawn offscreen with OSMesa: a video "
      "(--video FILE.mp4 or FILE.gif: every episode in the one file, one after another) and/or "
      "one PNG per frame in --out DIR (epEEE_tTTTTTT.png, T the scene's clock: DeepSea env "
      "steps, ROMAN physics steps). A frame per env step, or every --every clock steps; the first "
      "and last of each episode always. With --policy checkpoint the run's own scene flags "
      "(RUN/config.json) are used, as ige eval does; given flags override them.");
  o->scene.add_to(cmd);
  cmd->add_option("--policy", o->policy, "random, oracle or checkpoint")->capture_default_str();
  cmd->add_option("--checkpoint", o->checkpoint,
                  "Run folder of a trained policy (with --policy "
                  "checkpoint); its scene flags are used");
  cmd->add_option("--epsilon", o->epsilon,
                  "--policy oracle: the share of decisions that take a uniformly random action; "
                  "the first episode is `ige rollout --policy oracle --epsilon E --seed S`'s, "
                  "decision for decision (film an exploring episode rollout printed)")
      ->capture_default_str();
  cmd->add_option("--episodes", o->episodes, "Episodes to play, 1 to 999")->capture_default_str();
  cmd->add_option("--width", o->width, "Frame width in pixels, 1 to 8192 (even for MP4)")
      ->capture_default_str();
  cmd->add_option("--height", o->height, "Frame height in pixels, 1 to 8192 (even for MP4)")
      ->capture_default_str();
  o->every_opt = cmd->add_option("--every", o->every,
                                 "A frame every N clock steps (roman: physics steps, any N, "
                                 "independent of --decision-steps; default: every env step); the "
                                 "first and last always");
  cmd->add_option("--out", o->out, "Folder for PNG frames (created if missing)");
  cmd->add_option("--video", o->video,
                  "Video file: .mp4 (H.264, libx264) or .gif; all episodes in this one file");
  cmd->add_option(
      "--poses", o->poses,
      "CSV file of every moving shape's pose per frame (episode, clock, object, shape "
      "index, position in metres, orientation quaternion x,y,z,w), the state each frame "
      "shows; written when the film ends (its folder must exist)");
  cmd->add_option("--fps", o->fps,
                  "Video frame rate (default: deepsea 4 steps/s; roman real time, physics rate / "
                  "--every, times --speed)");
  cmd->add_option("--speed", o->speed, "roman: playback speed factor of the default --fps")
      ->capture_default_str();
  cmd->add_option("--hud", o->hud,
                  "true|false: step and time, action or skill, reward, success at the end, roman's "
                  "OI states (default: true with --video, false for PNGs only)");
  cmd->add_option("--aa", o->aa,
                  "true|false: 4x MSAA anti-aliasing of 3-D frames (about 3x the draw time)")
      ->capture_default_str();
  cmd->add_option("--shadows", o->shadows, "true|false: the key light's shadows (3-D frames)")
      ->capture_default_str();
  cmd->add_option("--camera", o->camera,
                  "Camera preset: default, front, side, top, robot (roman: the robot's own camera)")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed of the env and the random policy")
      ->capture_default_str();
  cmd->add_option("--camera-pos", o->camera_pos, "Eye position x,y,z in metres (default: scene's)");
  cmd->add_option("--camera-target", o->camera_target,
                  "Point at the image centre x,y,z (default: scene's)");
  cmd->add_option("--fov", o->fov, "Vertical field of view in degrees (default 45)");
  cmd->add_option("--png-level", o->png.compression_level, "zlib level 0 to 9")
      ->capture_default_str();
  cmd->add_option("--png-filter", o->png.filter, "PNG row filter: none, sub, up, paeth, all")
      ->capture_default_str();
  cmd->add_flag("--vision-debug", o->vision_debug,
                "Also write, per frame, the robot camera's view and its object-id image (the env's "
                "own camera: its size and tracked objects) to OUT/vision/ (EEE_tTTTTTT_view.png, "
                "_ids.png)");
  cmd->add_flag("--quiet", o->quiet, "no progress output (a bar with an ETA on a terminal)");
  cmd->callback([o] { run_render(*o); });
});

}  // namespace
}  // namespace ige::app
