#include "runner/film.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "engine/batch_env.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "runner/evaluation.hpp"
#include "scenes/registry.hpp"
#include "systems/render/video.hpp"
#ifdef IGE_ROMAN_VISION
#include "systems/vision/vision.hpp"
#endif

namespace ige::run {
namespace {

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

}  // namespace

struct Film::Impl {
  VecEnv& env;
  FilmSpec spec;
  const SceneGeometry* geometry = nullptr;
  const SceneInfo* scene = nullptr;  // the env's registry entry (its film hooks), or null
  BatchEnv* batch = nullptr;
  bool inside = false;  // the scene has a clock: frames inside a step (the substep observer)
  int dps = 1;          // clock steps per env step
  double hz = 0;        // clock steps per second (0: no time)
  render::View view;
  std::string camera_note;
  std::unique_ptr<render::Renderer> renderer;
  std::unique_ptr<render::HudPainter> hud;
  std::vector<ShapeInstance> shapes;
  // FilmSpec::shapes: the collision shapes of the last capture, the state the next frame shows
  // (inside a step the last capture is the step's last clock step, before any auto-reset).
  std::vector<ShapeInstance> frame_shapes;
  std::vector<ShapeInstance> trail;
  bool have_trail_point = false;
  float trail_last[2] = {0, 0};
  // The episode being played.
  int episode = 0;
  int64_t steps = 0;  // env steps done
  double ret = 0, last_reward = 0;
  bool any_reward = false;
  std::string action_name = "start";
  std::vector<uint8_t> pending;  // inside: the frame at the end of the last step, no HUD
  int frames = 0;
  const std::function<void(const FilmFrame&)>* sink = nullptr;

  Impl(VecEnv& e, const FilmSpec& s) : env(e), spec(s) {}

  // The env's state now, drawn in 3-D (no HUD) into the renderer's frame.
  void capture() {
    if (spec.shapes) geometry->shapes(0, frame_shapes);
    geometry->visual_shapes(0, shapes);
    const size_t n = shapes.size();
    shapes.insert(shapes.end(), view.backdrop.begin(), view.backdrop.end());
    shapes.insert(shapes.end(), trail.begin(), trail.end());
    renderer->draw(shapes, view.camera, view.lighting);
    shapes.resize(n);
  }

  // A grid world's trail: a dot at every cell the agent stood on, joined by lines.
  void extend_trail() {
    if (view.grid_cols == 0) return;
    geometry->visual_shapes(0, shapes);
    for (const ShapeInstance& s : shapes) {
      if (s.category != ShapeInstance::Category::kActor) continue;
      const float x = s.pos[0], y = s.pos[1];
      const float rgb[3] = {0.45f, 0.62f, 1.0f};
      ShapeInstance dot;
      dot.kind = ShapeKind::kBox;
      dot.category = ShapeInstance::Category::kScenery;
      dot.size[0] = dot.size[1] = 0.16f, dot.size[2] = 0.001f;
      dot.pos[0] = x, dot.pos[1] = y, dot.pos[2] = 0.03f;
      for (int k = 0; k < 3; ++k) dot.rgb[k] = rgb[k];
      if (have_trail_point && (x != trail_last[0] || y != trail_last[1])) {
        ShapeInstance seg = dot;
        const float dx = x - trail_last[0], dy = y - trail_last[1];
        const float len = std::sqrt(dx * dx + dy * dy), th = std::atan2(dy, dx);
        seg.size[0] = 0.5f * len, seg.size[1] = 0.06f;
        seg.pos[0] = 0.5f * (x + trail_last[0]), seg.pos[1] = 0.5f * (y + trail_last[1]);
        seg.pos[2] = 0.028f;
        seg.quat[0] = 0, seg.quat[1] = 0, seg.quat[2] = std::sin(0.5f * th),
        seg.quat[3] = std::cos(0.5f * th);
        trail.push_back(seg);
      }
      trail.push_back(dot);
      trail_last[0] = x, trail_last[1] = y;
      have_trail_point = true;
      break;
    }
  }

  render::Hud make_hud(int64_t clock, bool last, bool success, bool truncated) const {
    render::Hud h;
    const TaskInfo& task = env.task();
    SceneHud own;
    const bool has_own = scene && scene->film_hud;
    if (has_own) own = scene->film_hud(env, last);
    if (has_own) {
      h.lines.push_back(
          own.title +
          (hz > 0 ? "  " + fmt("%.2f s", static_cast<double>(clock) / hz) : std::string()) +
          "  step " + std::to_string(clock));
      h.lines.push_back(own.action_word + ": " + action_name);
    } else {
      h.lines.push_back(task.scene + " " + task.variant + "  step " + std::to_string(clock) + "/" +
                        std::to_string(task.max_episode_steps));
      h.lines.push_back("action: " + action_name);
    }
    h.lines.push_back((any_reward ? fmt("reward %+.2f", last_reward) : std::string("reward -")) +
                      fmt("  return %.2f", ret));
    if (last) {
      h.banner = success ? "SUCCESS" : truncated ? "TIME UP" : "FAILED";
      if (!success) h.banner_rgb[0] = 0.8f, h.banner_rgb[1] = 0.15f, h.banner_rgb[2] = 0.12f;
    }
    for (const auto& [label, on] : own.marks) h.marks.push_back(render::HudMark{label, on});
    return h;
  }

  // Paints the HUD over `rgba` (the renderer's frame or a kept copy) and hands it to the sink.
  void emit(uint8_t* rgba, int64_t clock, bool last, bool success, bool truncated) {
    if (hud)
      hud->draw(rgba, spec.width, spec.height, /*bottom_up=*/true,
                make_hud(clock, last, success, truncated));
    FilmFrame f;
    f.rgba = rgba;
    f.width = spec.width;
    f.height = spec.height;
    f.episode = episode;
    f.clock = clock;
    f.last = last;
    if (spec.shapes) f.shapes = &frame_shapes;
    (*sink)(f);
    ++frames;
  }
};

Film::Film(VecEnv& env, const FilmSpec& spec) : impl_(std::make_unique<Impl>(env, spec)) {
  Impl& m = *impl_;
  render::check_frame_size(spec.width, spec.height);
  if (spec.every < 0)
    throw UsageError("--every must be at least 1, got " + std::to_string(spec.every));
  if (spec.fov != 0 && (spec.fov <= 0 || spec.fov >= 180))
    throw UsageError("--fov must be between 0 and 180 degrees, got " + std::to_string(spec.fov));
  if (env.num_envs() < 1) throw UsageError("film: the env has no instance");
  m.geometry = &require<SceneGeometry>(env, "a film");
  m.scene = find_scene(env.task().scene);
  m.batch = dynamic_cast<BatchEnv*>(&env);
  if (m.scene && m.scene->film_clock) {
    const SceneClock c = m.scene->film_clock(env);
    m.inside = true;
    m.dps = c.per_step;
    m.hz = c.hz;
  }
  if (m.inside && !m.batch)
    throw RuntimeFailure("film: frames inside a step need a BatchEnv's schedule");

  const float aspect = static_cast<float>(spec.width) / static_cast<float>(spec.height);
  m.geometry->visual_shapes(0, m.shapes);
  if (spec.camera == "robot") {
#ifdef IGE_ROMAN_VISION
    const bool has_camera = m.scene && m.scene->vision;
    const vision::VisionSystem* vis = has_camera ? m.scene->vision(env) : nullptr;
    if (!vis)
      throw UsageError("--camera robot: " +
                       (has_camera ? std::string("this env's perception is truth (no camera); "
                                                 "give --perception camera, or another --camera")
                                   : "--scene " + env.task().scene + " has no robot camera"));
    m.view = render::preset_view("default", m.shapes, aspect, spec.height);
    m.view.camera = vis->camera(0);
    m.view.camera.far_plane = 50.0f;  // the floor beyond what the robot's rays reach
    m.camera_note = "the robot's camera (" + std::to_string(vis->config().width) + "x" +
                    std::to_string(vis->config().height) + " in the env)";
#else
    throw UsageError("--camera robot: this build has no vision (Embree)");
#endif
  } else {
    m.view = render::preset_view(spec.camera, m.shapes, aspect, spec.height);
    m.camera_note = spec.camera + " camera";
  }
  Camera& cam = m.view.camera;
  if (spec.eye_given || spec.target_given) {
    cam.projection = Camera::Projection::kPerspective;
    cam.up[0] = 0, cam.up[1] = 0, cam.up[2] = 1;
    cam.near_plane = 0.01f, cam.far_plane = 1000.0f;
    if (spec.eye_given) std::copy(spec.eye, spec.eye + 3, cam.eye);
    if (spec.target_given) std::copy(spec.target, spec.target + 3, cam.target);
    m.camera_note = "camera at --camera-pos / --camera-target";
  }
  if (spec.fov != 0) {
    if (cam.projection == Camera::Projection::kOrthographic)
      throw UsageError(
          "--fov: the default " + env.task().scene +
          " view is orthographic (top-down); give --camera-pos for a perspective view");
    cam.fov_y_deg = spec.fov;
  }
  if (m.view.grid_cols == 0) {  // a grid world's view keeps its exact, unshadowed cells
    m.view.lighting.antialias = spec.antialias;
    m.view.lighting.shadows = spec.shadows;
  }
  m.renderer = std::make_unique<render::Renderer>(spec.width, spec.height);
  if (spec.hud) m.hud = std::make_unique<render::HudPainter>(spec.height);
}

Film::~Film() = default;

int Film::clock_per_step() const {
  return impl_->dps;
}
double Film::seconds_per_clock() const {
  return impl_->hz > 0 ? 1.0 / impl_->hz : 0.0;
}
double Film::real_time_fps() const {
  const Impl& m = *impl_;
  if (m.hz <= 0) return 4.0;  // DeepSea: four steps a second
  const int every = m.spec.every > 0 ? m.spec.every : m.dps;
  return m.hz / every;
}
std::string Film::describe() const {
  return impl_->camera_note;
}
const render::View& Film::view() const {
  return impl_->view;
}

FilmedEpisode Film::play(int episode, uint64_t reset_seed, const std::function<int32_t()>& act,
                         const std::function<void(const FilmFrame&)>& sink) {
  Impl& m = *impl_;
  m.env.reset(reset_seed);
  m.episode = episode;
  m.steps = 0;
  m.ret = 0;
  m.last_reward = 0;
  m.any_reward = false;
  m.action_name = "start";
  m.frames = 0;
  m.sink = &sink;
  m.trail.clear();
  m.have_trail_point = false;
  m.extend_trail();
  m.capture();
  m.emit(m.renderer->mutable_rgba(), 0, false, false, false);

  const int every = m.spec.every;
  const size_t frame_bytes = static_cast<size_t>(m.spec.width) * m.spec.height * 4;
  // A step of several clock steps (ROMAN's decision): a frame at every multiple of --every inside
  // it; the step's last clock step is kept (no HUD yet) and handed on after the step, when its
  // reward and whether the episode ended are known (the env's auto-reset has moved the bodies
  // back by then).
  struct ObserverGuard {
    BatchEnv* b;
    ~ObserverGuard() {
      if (b) b->schedule().set_substep_observer({});
    }
  } guard{m.inside ? m.batch : nullptr};
  if (m.inside) {
    m.pending.resize(frame_bytes);
    m.batch->schedule().set_substep_observer([&m, every, frame_bytes](int env, int k) {
      if (env != 0) return;
      const int64_t clock = m.steps * m.dps + k + 1;
      if (k == m.dps - 1) {
        m.capture();
        std::copy(m.renderer->rgba(), m.renderer->rgba() + frame_bytes, m.pending.begin());
      } else if (every > 0 && clock % every == 0) {
        m.capture();
        m.emit(m.renderer->mutable_rgba(), clock, false, false, false);
      }
    });
  }

  const TaskInfo& task = m.env.task();
  const NamedActions* per_state = m.env.capability<NamedActions>();
  std::vector<int32_t> named(task.action_names.size());
  FilmedEpisode out;
  for (;;) {
    const int32_t a = act();
    // The move's name: bsuite DeepSea's actions mean different moves per cell.
    m.action_name = std::to_string(a);
    if (!per_state) {
      if (a >= 0 && static_cast<size_t>(a) < task.action_names.size())
        m.action_name = task.action_names[static_cast<size_t>(a)];
    } else {
      per_state->named_actions(named);
      for (size_t j = 0; j < named.size(); ++j)
        if (named[j] == a) m.action_name = task.action_names[j];
    }
    m.env.step(std::span<const int32_t>(&a, 1));
    ++m.steps;
    m.last_reward = m.env.rewards()[0];
    m.any_reward = true;
    m.ret += m.last_reward;
    const bool term = m.env.terminated()[0] != 0, trunc = m.env.truncated()[0] != 0;
    const bool done = term || trunc;
    const bool success = done && m.env.is_success(0, m.ret);
    const int64_t clock = m.steps * m.dps;
    const bool due = every > 0 ? clock % every == 0 : true;
    if (m.inside) {
      if (due || done) m.emit(m.pending.data(), clock, done, success, trunc && !term);
    } else {
      m.extend_trail();
      if (due || done) {
        m.capture();
        m.emit(m.renderer->mutable_rgba(), clock, done, success, trunc && !term);
      }
    }
    if (done) {
      out.success = success;
      out.clock = clock;
      break;
    }
  }
  out.frames = m.frames;
  out.steps = m.steps;
  out.episode_return = m.ret;
  m.sink = nullptr;
  return out;
}

int film_checkpoint(const std::string& dir, const std::string& scene, const SceneArgs& args,
                    const std::string& path, uint64_t seed) {
  Executor exec(1);
  auto env = make_env(scene, args, 1, exec);
  EnvZeroPolicy policy("checkpoint", *env, seed, dir);
  FilmSpec spec;
  spec.width = 320, spec.height = 240;
  if (scene_info(scene).film_clock) spec.every = 100;  // a frame every 100 clock steps
  env->reset(seed);
  Film film(*env, spec);
  render::VideoWriter video(path, spec.width, spec.height, film.real_time_fps());
  film.play(
      0, seed, [&] { return policy.act(); },
      [&](const FilmFrame& f) { video.add(f.rgba, /*bottom_up=*/true); });
  video.finish();
  return video.frames();
}

}  // namespace ige::run
