#pragma once
/// Vision: a camera per env instance looks at the env's shapes with Embree rays and reports what
/// it sees: an object id and a depth per pixel, each object's pixel count, and which of the
/// tracked objects show (at least min_pixels pixels). No perception model: where a scene
/// perceives an object, and with what noise, is the scene's (scenes/roman/perception.*).
///
/// Data flow of one update, per env: SceneGeometry::shapes(env) -> instance transforms of that
/// env's Embree scene (embree_scenes.hpp: one instance per shape of prototypes built once per
/// distinct shape) -> one commit -> primary rays in 16-wide packets over 4x4 pixel tiles
/// (ray_cast.hpp) -> id and depth images and per-object pixel counts.
///
/// Threads: update() of disjoint env ranges may run side by side (every buffer is per env, the
/// prototypes are read-only after construction); nothing an env computes depends on which
/// thread computes it, so results are identical for any thread count. Vision draws no random
/// numbers.
///
/// Use from a scene (e.g. the gating env's perception, once per decision):
///   VisionSystem vision(*env.capability<SceneGeometry>(), num_envs, cfg);      // after the shapes
///   exist vision.update_env(env);                                   // in the per-env system if
///   (vision.visible(env, id)) ...
///
/// Embree lives only in this folder's .cpp files and its internal headers (embree_scenes.hpp,
/// ray_cast.hpp); this header exposes plain types.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/camera.hpp"
#include "engine/executor.hpp"
#include "engine/geometry.hpp"

namespace ige::vision {

class EmbreeScenes;

struct VisionConfig {
  /// Every env's camera at construction (set_camera() changes one env's). Perspective only; its
  /// near and far planes bound the rays (a hit outside them is background).
  Camera camera;
  int width = 160;   ///< image width, pixels, 1 to 4096
  int height = 120;  ///< image height, pixels, 1 to 4096
  /// An object counts as visible when at least this many pixels of the id image show it (>= 1).
  int min_pixels = 4;
  /// Objects whose visibility is reported (names from object_names()). Empty: every object that
  /// has a shape of category kTaskObject in env 0.
  std::vector<std::string> tracked;
  /// Keep the id and depth images (the render debug view reads them). Off: only the per-object
  /// pixel counts are kept, which saves 6 bytes per pixel and env.
  bool store_images = true;
  /// Rays per Embree call: 16 (4x4 tiles, rtcIntersect16), 8 (4x2, rtcIntersect8), 4 (2x2,
  /// rtcIntersect4) or 1 (rtcIntersect1 per pixel). 16 measured fastest on AVX-512 (bench README).
  int packet = 16;
  /// Cast only the pixels that can show a tracked object: those inside the image rectangle of
  /// some tracked shape's bounding sphere (the whole image when one straddles the camera's plane;
  /// none for a shape wholly behind it). The tracked objects' pixel counts and visibility are
  /// exactly those of the whole image; every other object's pixel count is 0. Needs store_images
  /// off.
  bool tracked_pixels_only = false;
};

/// Throws ige::UsageError naming the field when a value is out of range.
void validate(const VisionConfig& cfg);

/// The unnormalised direction of the centre ray of pixel (x, y) of a `width` x `height` image
/// seen by the perspective camera `c` (x to the right, y down): forward + u * right + v * up with
/// (u, v) the pixel centre on an image plane at distance 1, so its component along the view is 1
/// and the ray parameter of a hit is its depth.
Eigen::Vector3f pixel_ray(const Camera& c, int width, int height, int x, int y);

/// Per-env cameras, images, pixel counts and visibility over a scene's shapes.
class VisionSystem {
 public:
  static constexpr uint16_t kNoObject = 0xFFFF;  ///< id-image value of background pixels

  /// Builds one Embree prototype per distinct (kind, size) shape and one instanced scene per env.
  /// `geometry` must outlive the system; every env must list the same number of shapes (their
  /// poses, and which objects they belong to, may differ). Throws UsageError for a bad config or
  /// an unknown tracked name, RuntimeFailure when Embree cannot start.
  VisionSystem(const SceneGeometry& geometry, int num_envs, VisionConfig cfg);
  ~VisionSystem();
  VisionSystem(const VisionSystem&) = delete;
  VisionSystem& operator=(const VisionSystem&) = delete;

  /// Reads the shapes of envs [env_begin, env_end), moves what moved, casts the pixels and
  /// updates images, pixel counts and visibility. Call from a system fused per env range.
  void update(int env_begin, int env_end);
  /// update() of the single env `env`.
  void update_env(int env);
  /// update() over all envs, split over the executor's threads.
  void update_all(Executor& exec);

  int num_envs() const { return num_envs_; }
  const VisionConfig& config() const { return cfg_; }
  const Camera& camera(int env) const { return cameras_[static_cast<size_t>(env)]; }
  /// Changes env `env`'s camera (the image size stays the configured one).
  void set_camera(int env, const Camera& cam);

  /// Object names (index = object id) and the id of `name`, or -1.
  const std::vector<std::string>& object_names() const { return names_; }
  int object_id(const std::string& name) const;
  /// Object ids whose visibility is reported, in the order of config().tracked.
  const std::vector<uint16_t>& tracked() const { return tracked_; }

  /// Pixels of `object` in env's last id image (any object id, tracked or not; 0 for an untracked
  /// one with VisionConfig::tracked_pixels_only).
  uint32_t pixel_count(int env, int object) const;
  /// pixel_count >= min_pixels after the last update.
  bool visible(int env, int object) const { return pixel_count(env, object) >= min_pixels_u(); }

  /// Row-major width x height images of the last update (empty when store_images is off):
  /// object id per pixel (kNoObject for background) and depth along the view axis in metres
  /// (+infinity for background).
  std::span<const uint16_t> id_image(int env) const;
  std::span<const float> depth_image(int env) const;

  /// Rays cast so far, over all envs.
  uint64_t rays_cast() const;
  /// A hash over every env's images and pixel counts, in env order.
  uint64_t state_hash() const;
  /// Bytes this system holds per env: its buffers plus the Embree memory of the per-env scenes
  /// (measured with Embree's memory monitor); the shared prototypes are counted once, divided.
  double bytes_per_env() const;

 private:
  uint32_t min_pixels_u() const { return static_cast<uint32_t>(cfg_.min_pixels); }

  const SceneGeometry& geometry_;
  int num_envs_;
  VisionConfig cfg_;
  std::vector<std::string> names_;
  std::vector<uint16_t> tracked_;
  std::vector<uint8_t> is_tracked_;  // per object id
  std::vector<Camera> cameras_;
  size_t pixels_ = 0;
  // Per env, flat: counts_[env * num_objects + object], images [env * pixels + pixel].
  std::vector<uint32_t> counts_;
  std::vector<uint16_t> ids_;
  std::vector<float> depth_;
  std::vector<uint64_t> rays_;  // per env, so ranges never share a counter
  std::unique_ptr<EmbreeScenes> scenes_;
};

/// An id image as colours for people to look at: each object id its own hue (golden-ratio steps
/// round the colour wheel, so neighbouring ids differ), background black; RGBA, rows as given.
void colour_ids(std::span<const uint16_t> ids, std::vector<uint8_t>& rgba);

}  // namespace ige::vision
