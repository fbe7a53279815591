// `ige render`: plays episodes of one env instance and writes a PNG frame per step (or every N
// steps) with the OSMesa renderer, then says where the frames went.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "apps/command.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "runner/evaluation.hpp"
#include "runner/progress.hpp"
#include "scenes/registry.hpp"
#include "scenes/roman/roman_env.hpp"
#include "systems/render/camera.hpp"
#include "systems/render/png_writer.hpp"
#include "systems/render/renderer.hpp"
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
  std::string out;
  uint64_t seed = 0;
  std::string camera_pos, camera_target;
  float fov = 0;
  render::PngOptions png;
  bool vision_debug = false, quiet = false;
};

// The vision system's own camera as a render camera: the same pinhole (vertical field of view,
// aspect width / height), so the two images line up pixel for pixel.
render::Camera render_camera(const vision::Camera& v, float far) {
  render::Camera c;
  c.projection = render::Camera::Projection::kPerspective;
  for (int k = 0; k < 3; ++k)
    c.eye[k] = v.position[k], c.target[k] = v.target[k], c.up[k] = v.up[k];
  c.fov_y_deg = v.vfov_deg;
  c.near_plane = 0.01f;
  c.far_plane = far;
  return c;
}

// "x,y,z" -> three floats, or a UsageError naming the flag.
void parse_vec3(const std::string& flag, const std::string& text, float out[3]) {
  std::istringstream in(text);
  char c1 = 0, c2 = 0;
  std::string rest;
  if (!(in >> out[0] >> c1 >> out[1] >> c2 >> out[2]) || c1 != ',' || c2 != ',' || (in >> rest))
    throw UsageError(flag + ": expected three comma-separated numbers x,y,z, got '" + text + "'");
}

std::string frame_name(int episode, int t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "ep%03d_t%06d.png", episode, t);
  return buf;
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
  if (o.policy == "checkpoint" && o.checkpoint.empty())
    throw UsageError("--policy checkpoint needs --checkpoint DIR (a run folder of ige train)");
  if (o.policy != "checkpoint" && !o.checkpoint.empty())
    throw UsageError("--checkpoint is only used with --policy checkpoint");
  if (o.fov != 0 && (o.fov <= 0 || o.fov >= 180))
    throw UsageError("--fov must be between 0 and 180 degrees, got " + std::to_string(o.fov));
  float cam_pos[3], cam_target[3];
  if (!o.camera_pos.empty()) parse_vec3("--camera-pos", o.camera_pos, cam_pos);
  if (!o.camera_target.empty()) parse_vec3("--camera-target", o.camera_target, cam_target);

  Executor exec(1);
  auto env = make_env(o.scene.scene(), o.scene.args(), 1, exec);
  const SceneGeometry* geometry = env->geometry();
  if (!geometry) throw UsageError("--scene " + o.scene.scene() + " has no geometry to draw");
  EnvZeroPolicy policy(o.policy, *env, o.seed, o.checkpoint);
  // Frames are named by the step count of the scene's clock: env steps for DeepSea, physics steps
  // for ROMAN, whose env step (one gating decision) runs --decision-steps physics steps. The
  // scene gives no hook inside a decision, so ROMAN frames come at decision boundaries and
  // --every must be a multiple of --decision-steps (lower that for finer frames: ROMAN's own
  // scenes decide every 100 steps).
  int clock_per_step = 1;
  if (const auto* r = dynamic_cast<const roman::RomanEnv*>(env.get()))
    clock_per_step = r->config().decision_steps;
  const int every = every_given ? o.every : clock_per_step;
  if (every % clock_per_step != 0)
    throw UsageError("--every " + std::to_string(every) +
                     ": roman frames come once per decision, every --decision-steps (" +
                     std::to_string(clock_per_step) +
                     ") physics steps; give a multiple of it, or lower --decision-steps (e.g. "
                     "--decision-steps 100 --every 100)");
  const int every_steps = every / clock_per_step;
  if (o.vision_debug && !dynamic_cast<const roman::RomanEnv*>(env.get()))
    throw UsageError("--vision-debug: only --scene roman has a vision camera");

  // The camera is fixed for the whole run: the scene's default view of its start state, unless
  // the flags place it.
  env->reset(o.seed);
  std::vector<ShapeInstance> shapes;
  geometry->shapes(0, shapes);
  const float aspect = static_cast<float>(o.width) / static_cast<float>(o.height);
  render::View view = render::default_view(shapes, aspect);
  render::Camera& cam = view.camera;
  if (!o.camera_pos.empty() || !o.camera_target.empty()) {
    cam.projection = render::Camera::Projection::kPerspective;
    cam.up[0] = 0, cam.up[1] = 0, cam.up[2] = 1;
    cam.near_plane = 0.01f, cam.far_plane = 1000.0f;
    if (!o.camera_pos.empty()) std::copy(cam_pos, cam_pos + 3, cam.eye);
    if (!o.camera_target.empty()) std::copy(cam_target, cam_target + 3, cam.target);
  }
  if (o.fov != 0) {
    if (cam.projection == render::Camera::Projection::kOrthographic)
      throw UsageError(
          "--fov: the default " + env->task().scene +
          " view is orthographic (top-down); give --camera-pos for a perspective view");
    cam.fov_y_deg = o.fov;
  }

  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec || !fs::is_directory(o.out))
    throw UsageError("--out: cannot create folder '" + o.out + "'" +
                     (ec ? ": " + ec.message() : ": a file of that name exists"));

  // --vision-debug: what the robot's ray-cast camera sees (systems/vision over the same shapes),
  // drawn from that camera, and its object-id image, into OUT/vision/.
  std::unique_ptr<vision::VisionSystem> vis;
  std::unique_ptr<render::Renderer> vis_renderer;
  std::vector<Pcg32> vis_rng{Pcg32::from(o.seed, 0x766973696f6eULL)};
  std::vector<uint8_t> id_rgba;
  const fs::path vis_dir = fs::path(o.out) / "vision";
  if (o.vision_debug) {
    vision::VisionConfig vc;
    vc.store_images = true;
    vis = std::make_unique<vision::VisionSystem>(*geometry, 1, vc);
    vis_renderer = std::make_unique<render::Renderer>(vc.camera.width, vc.camera.height);
  }
  if (vis) {
    fs::create_directories(vis_dir, ec);
    if (ec)
      throw UsageError("--out: cannot create folder '" + vis_dir.string() + "': " + ec.message());
  }

  render::Renderer renderer(o.width, o.height);
  int frames = 0;
  std::string first, last;
  auto frame = [&](int episode, int t) {
    geometry->shapes(0, shapes);
    const size_t scene_shapes = shapes.size();
    shapes.insert(shapes.end(), view.floor.begin(), view.floor.end());
    renderer.draw(shapes, view.camera, view.lighting);
    shapes.resize(scene_shapes);  // the vision camera sees the scene's shapes only
    std::string name = frame_name(episode, t);
    render::write_png((fs::path(o.out) / name).string(), renderer.rgba(), o.width, o.height,
                      /*bottom_up=*/true, o.png);
    if (vis) {
      vis->update(0, 1, vis_rng);
      const vision::Camera& vcam = vis->camera(0);
      vis_renderer->draw(shapes, render_camera(vcam, vis->config().far), view.lighting);
      const std::string stem = name.substr(0, name.size() - 4);
      render::write_png((vis_dir / (stem + "_view.png")).string(), vis_renderer->rgba(), vcam.width,
                        vcam.height, /*bottom_up=*/true, o.png);
      vision::colour_ids(vis->id_image(0), id_rgba);
      render::write_png((vis_dir / (stem + "_ids.png")).string(), id_rgba.data(), vcam.width,
                        vcam.height, /*bottom_up=*/false, o.png);
    }
    if (frames++ == 0) first = name;
    last = name;
  };

  // Progress in env steps, each episode counted at the task's longest until it ends.
  const int64_t longest = std::max<int64_t>(1, env->task().max_episode_steps);
  run::TerminalProgress bar(!o.quiet, "render ");
  for (int ep = 0; ep < o.episodes; ++ep) {
    // Each episode starts from a reset of its own (seeded as `ige eval` seeds its rounds, so
    // episode 0 is eval's first); the policy's random stream runs on.
    env->reset(o.seed + static_cast<uint64_t>(ep) * 1000003ull);
    if (vis) vis->reset_env(0);
    frame(ep, 0);
    for (int t = 1;; ++t) {
      int32_t a = policy.act();
      env->step(std::span<const int32_t>(&a, 1));
      const bool done = env->terminated()[0] || env->truncated()[0];
      if (t % every_steps == 0 || done) frame(ep, t * clock_per_step);
      bar.update(ep * longest + (done ? longest : std::min<int64_t>(t, longest - 1)),
                 o.episodes * longest);
      if (done) break;
    }
  }
  bar.close();
  std::printf("ige render: %d frames of %d episode%s (%s, %dx%d) written to %s (%s .. %s)\n",
              frames, o.episodes, o.episodes == 1 ? "" : "s", env->task().scene.c_str(), o.width,
              o.height, fs::absolute(o.out).lexically_normal().string().c_str(), first.c_str(),
              last.c_str());
  if (vis)
    std::printf("ige render: the vision camera's view and object-id image of each frame in %s\n",
                fs::absolute(vis_dir).lexically_normal().string().c_str());
}

CommandRegistrar reg("render", [](CLI::App& app) {
  auto o = std::make_shared<RenderOptions>();
  auto* cmd = app.add_subcommand(
      "render",
      "Play episodes of one env instance and write one PNG frame per step (or every --every "
      "steps, and always the last) to --out as epEEE_tTTTTTT.png, drawn offscreen with OSMesa. "
      "Turn them into a video with e.g. ffmpeg -framerate 10 -i DIR/ep000_t%06d.png out.mp4.");
  o->scene.add_to(cmd);
  cmd->add_option("--policy", o->policy, "random, oracle or checkpoint")->capture_default_str();
  cmd->add_option("--checkpoint", o->checkpoint,
                  "Run folder of a trained policy (with --policy "
                  "checkpoint)");
  cmd->add_option("--episodes", o->episodes, "Episodes to play, 1 to 999")->capture_default_str();
  cmd->add_option("--width", o->width, "Frame width in pixels, 1 to 8192")->capture_default_str();
  cmd->add_option("--height", o->height, "Frame height in pixels, 1 to 8192")
      ->capture_default_str();
  o->every_opt = cmd->add_option("--every", o->every,
                                 "A frame every N steps (roman: physics steps, a multiple of "
                                 "--decision-steps; default: "
                                 "every env step); the first and last always");
  cmd->add_option("--out", o->out, "Folder for the frames (created if missing)")->required();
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
                "Also write, per frame, the vision camera's view and its object-id image to "
                "OUT/vision/ (EEE_tTTTTTT_view.png, _ids.png)");
  cmd->add_flag("--quiet", o->quiet, "no progress output (a bar with an ETA on a terminal)");
  cmd->callback([o] { run_render(*o); });
});

}  // namespace
}  // namespace ige::app
