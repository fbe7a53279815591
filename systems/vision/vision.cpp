#include "systems/vision/vision.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <limits>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "systems/vision/embree_scenes.hpp"
#include "systems/vision/ray_cast.hpp"

namespace ige::vision {
namespace {

void check_camera(const Camera& c, const char* what) {
  auto fail = [&](const std::string& m) { throw UsageError(std::string(what) + ": " + m); };
  if (c.projection != Camera::Projection::kPerspective) fail("vision cameras are perspective");
  if (!(c.fov_y_deg > 0.0f && c.fov_y_deg < 180.0f)) fail("fov_y_deg must be in (0, 180) degrees");
  if (!(c.near_plane >= 0.0f && c.far_plane > c.near_plane))
    fail("near_plane must be >= 0 and far_plane beyond it (metres)");
  const Eigen::Vector3f d = Eigen::Vector3f(c.target[0], c.target[1], c.target[2]) -
                            Eigen::Vector3f(c.eye[0], c.eye[1], c.eye[2]);
  if (!(d.norm() > 1e-6f)) fail("target must differ from eye");
  if (!(d.normalized().cross(Eigen::Vector3f(c.up[0], c.up[1], c.up[2])).norm() > 1e-4f))
    fail("up must not be parallel to the view");
}

// One scratch shape list and rectangle list per thread: update() runs inside a range task and
// must not allocate once the lists have grown to the scene's size.
std::vector<ShapeInstance>& scratch_shapes() {
  thread_local std::vector<ShapeInstance> v;
  return v;
}
std::vector<int>& scratch_rects() {
  thread_local std::vector<int> v;
  return v;
}

}  // namespace

void validate(const VisionConfig& cfg) {
  if (cfg.width < 1 || cfg.height < 1 || cfg.width > 4096 || cfg.height > 4096)
    throw UsageError("vision width and height must be 1 to 4096 pixels");
  if (cfg.min_pixels < 1) throw UsageError("vision min_pixels must be >= 1");
  if (cfg.packet != 1 && cfg.packet != 4 && cfg.packet != 8 && cfg.packet != 16)
    throw UsageError("vision packet must be 1, 4, 8 or 16");
  check_camera(cfg.camera, "vision camera");
  if (cfg.tracked_pixels_only && cfg.store_images)
    throw UsageError(
        "vision tracked_pixels_only needs store_images off (the images would be "
        "partial)");
}

Eigen::Vector3f pixel_ray(const Camera& c, int width, int height, int x, int y) {
  return pixel_dir(frame_of(c, width, height), x, y);
}

VisionSystem::VisionSystem(const SceneGeometry& geometry, int num_envs, VisionConfig cfg)
    : geometry_(geometry), num_envs_(num_envs), cfg_(std::move(cfg)) {
  validate(cfg_);
  if (num_envs_ < 1) throw UsageError("vision needs at least one env");
  names_ = geometry_.object_names();
  if (names_.size() >= kNoObject) throw UsageError("vision: too many object ids (max 65534)");

  std::vector<ShapeInstance> shapes;
  geometry_.shapes(0, shapes);
  if (cfg_.tracked.empty()) {
    for (const auto& s : shapes)
      if (s.category == ShapeInstance::Category::kTaskObject &&
          std::find(tracked_.begin(), tracked_.end(), s.object) == tracked_.end())
        tracked_.push_back(s.object);
    std::sort(tracked_.begin(), tracked_.end());
    for (uint16_t o : tracked_) cfg_.tracked.push_back(names_.at(o));
  } else {
    for (const auto& n : cfg_.tracked) {
      const int id = object_id(n);
      if (id < 0) {
        std::string all;
        for (const auto& x : names_) all += (all.empty() ? "" : ", ") + x;
        throw UsageError("vision tracked object '" + n + "' is not in the scene (objects: " + all +
                         ")");
      }
      if (std::find(tracked_.begin(), tracked_.end(), id) != tracked_.end())
        throw UsageError("vision tracked object '" + n + "' is listed twice");
      tracked_.push_back(static_cast<uint16_t>(id));
    }
  }
  is_tracked_.assign(names_.size(), 0);
  for (uint16_t o : tracked_) is_tracked_[o] = 1;

  cameras_.assign(static_cast<size_t>(num_envs_), cfg_.camera);
  pixels_ = static_cast<size_t>(cfg_.width) * static_cast<size_t>(cfg_.height);
  const auto ne = static_cast<size_t>(num_envs_);
  counts_.assign(ne * names_.size(), 0);
  rays_.assign(ne, 0);
  if (cfg_.store_images) {
    ids_.assign(ne * pixels_, kNoObject);
    depth_.assign(ne * pixels_, std::numeric_limits<float>::infinity());
  }
  scenes_ = std::make_unique<EmbreeScenes>(geometry_, num_envs_, names_.size());
  // Room for the shape list of this thread; other threads grow theirs on their first update.
  scratch_shapes().reserve(scenes_->num_shapes());
}

VisionSystem::~VisionSystem() = default;

int VisionSystem::object_id(const std::string& name) const {
  auto it = std::find(names_.begin(), names_.end(), name);
  return it == names_.end() ? -1 : static_cast<int>(it - names_.begin());
}

void VisionSystem::set_camera(int env, const Camera& cam) {
  check_camera(cam, "vision set_camera");
  IGE_ASSERT(env >= 0 && env < num_envs_, "env out of range");
  cameras_[static_cast<size_t>(env)] = cam;
}

uint32_t VisionSystem::pixel_count(int env, int object) const {
  IGE_ASSERT(
      env >= 0 && env < num_envs_ && object >= 0 && static_cast<size_t>(object) < names_.size(),
      "env or object out of range");
  return counts_[static_cast<size_t>(env) * names_.size() + static_cast<size_t>(object)];
}

std::span<const uint16_t> VisionSystem::id_image(int env) const {
  if (!cfg_.store_images) return {};
  return std::span<const uint16_t>(ids_).subspan(static_cast<size_t>(env) * pixels_, pixels_);
}
std::span<const float> VisionSystem::depth_image(int env) const {
  if (!cfg_.store_images) return {};
  return std::span<const float>(depth_).subspan(static_cast<size_t>(env) * pixels_, pixels_);
}

uint64_t VisionSystem::rays_cast() const {
  uint64_t n = 0;
  for (uint64_t r : rays_) n += r;
  return n;
}

uint64_t VisionSystem::state_hash() const {
  StateHasher h;
  const size_t no = names_.size();
  for (size_t e = 0; e < static_cast<size_t>(num_envs_); ++e) {
    h.add_bytes(&counts_[e * no], no * sizeof(uint32_t));
    if (cfg_.store_images) {
      h.add_bytes(&ids_[e * pixels_], pixels_ * sizeof(uint16_t));
      h.add_bytes(&depth_[e * pixels_], pixels_ * sizeof(float));
    }
  }
  return h.digest();
}

double VisionSystem::bytes_per_env() const {
  const auto ne = static_cast<double>(num_envs_);
  double own = 0;
  own += static_cast<double>(counts_.size() * sizeof(uint32_t));
  own += static_cast<double>(rays_.size() * sizeof(uint64_t));
  own += static_cast<double>(ids_.size() * sizeof(uint16_t) + depth_.size() * sizeof(float));
  own += static_cast<double>(cameras_.size() * sizeof(Camera));
  own += static_cast<double>(scenes_->bookkeeping_bytes());
  const double embree = static_cast<double>(scenes_->embree_bytes());
  return own / ne + embree / ne;
}

void VisionSystem::update_all(Executor& exec) {
  // One env is thousands of rays, so even a single env is a task worth its overhead.
  exec.parallel_for(num_envs_, 1, [&](int b, int e) { update(b, e); });
}

void VisionSystem::update(int env_begin, int env_end) {
  IGE_ASSERT(env_begin >= 0 && env_begin <= env_end && env_end <= num_envs_,
             "vision update: env range out of bounds");
  for (int env = env_begin; env < env_end; ++env) update_env(env);
}

void VisionSystem::update_env(int env) {
  IGE_ASSERT(env >= 0 && env < num_envs_, "vision update: env out of range");
  const auto e = static_cast<size_t>(env);
  const size_t no = names_.size();
  auto& shapes = scratch_shapes();
  geometry_.shapes(env, shapes);

  Frame f = frame_of(cameras_[e], cfg_.width, cfg_.height);
  f.scene = scenes_->sync(env, shapes);
  f.shapes = shapes.data();
  f.ids = cfg_.store_images ? &ids_[e * pixels_] : nullptr;
  f.depth = cfg_.store_images ? &depth_[e * pixels_] : nullptr;
  f.counts = &counts_[e * no];
  std::fill_n(f.counts, no, 0u);
  if (cfg_.tracked_pixels_only) {
    auto& rects = scratch_rects();
    if (tracked_rects(f, shapes, is_tracked_, rects)) {
      static const int kNoRect = 0;  // no tracked shape in view: a non-null list of none
      f.rects = rects.empty() ? &kNoRect : rects.data();
      f.num_rects = static_cast<int>(rects.size() / 4);
    }
  }
  rays_[e] += cast(f, cfg_.packet);
  if (f.rects)  // untracked objects were seen only in part: no count rather than a partial one
    for (size_t o = 0; o < no; ++o)
      if (!is_tracked_[o]) f.counts[o] = 0;
}

}  // namespace ige::vision
