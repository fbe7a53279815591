#pragma once
/// Vision: a camera per env instance looks at the env's shapes with Embree rays and reports, per
/// object, whether it is visible and where it is perceived to be.
///
/// Data flow of one update, per env: SceneGeometry::shapes(env) -> instance transforms of that
/// env's Embree scene (one instance per shape of prototypes built once per distinct shape) ->
/// one commit -> primary rays in 16-wide packets over 4x4 pixel tiles -> id and depth images,
/// per-object pixel counts and hit-point sums -> visible flags and perceived positions (anchor
/// plus Gaussian noise from the env's own Pcg32 stream).
///
/// Threads: update() of disjoint env ranges may run side by side (every buffer is per env, the
/// prototypes are read-only after construction); nothing an env computes depends on which
/// thread computes it, so results are identical for any thread count.
///
/// Use from a scene (e.g. the gating env's perception, once per decision):
///   VisionSystem vision(*env.geometry(), num_envs, cfg);      // after the shapes exist
///   vision.update_env(env, rng);                              // in the per-env system
///   if (vision.visible(env, id)) pos = vision.perceived_position(env, id);
///   vision.reset_env(env);                                    // when the env resets
///
/// Embree lives only in vision.cpp; this header exposes plain types.
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/executor.hpp"
#include "engine/geometry.hpp"
#include "engine/rng.hpp"

namespace ige::vision {

/// A pinhole camera. Pixel (x, y), x to the right and y down, row-major in the images, looks
/// along `dir = forward + u * right + v * up` from `position`, with u, v the pixel centre on an
/// image plane at distance 1 (so the ray parameter of a hit is its depth along `forward`).
struct Camera {
  // The default looks down onto the ROMAN workspace (robot base at the origin on the table top,
  // x forward, z up): from 1.4 m above a point just in front of the base to the middle of the
  // table, which takes in chest, drawer, cabinet, conveyor and button at once.
  Eigen::Vector3f position{0.2f, 0.0f, 1.4f};  ///< metres, world frame
  Eigen::Vector3f target{0.5f, 0.0f, 0.0f};    ///< point looked at, metres
  Eigen::Vector3f up{0.0f, 0.0f, 1.0f};        ///< world up hint (not parallel to the view)
  float vfov_deg = 60.0f;                      ///< vertical field of view, degrees, (0, 180)
  int width = 160;                             ///< pixels, >= 1
  int height = 120;                            ///< pixels, >= 1

  /// Unit forward, right and (orthogonal) up vectors of the view.
  void basis(Eigen::Vector3f& forward, Eigen::Vector3f& right, Eigen::Vector3f& true_up) const;
  /// The (unnormalised) direction of pixel (x, y)'s centre ray; its component along forward is 1.
  Eigen::Vector3f ray_direction(int x, int y) const;
};

struct VisionConfig {
  Camera camera;  ///< every env's camera at construction (set_camera() changes one env's)
  /// An object counts as visible when at least this many pixels of the id image show it (>= 1).
  int min_pixels = 4;
  /// Standard deviation of the Gaussian noise on every perceived position, centimetres, [0, 2].
  double noise_cm = 0.0;
  /// Objects whose visibility and position are computed (names from object_names()). Empty: every
  /// object that has a shape of category kTaskObject in env 0.
  std::vector<std::string> tracked;
  /// Where an object's perceived position is taken: `offset` (metres) in the frame of the
  /// object's first shape, so a body-fixed point such as a handle's grip or a button's top can be
  /// the anchor. Objects not listed use offset 0 (the first shape's centre).
  struct Anchor {
    std::string object;
    Eigen::Vector3f offset = Eigen::Vector3f::Zero();
  };
  std::vector<Anchor> anchors;
  /// Rays are dropped past this distance along the view (metres, > 0); such pixels are background.
  float far = 20.0f;
  /// Keep the id and depth images (the render debug view reads them). Off: only the per-object
  /// pixel counts are kept, which saves 6 bytes per pixel and env.
  bool store_images = true;
  /// Rays per Embree call: 16 (4x4 tiles, rtcIntersect16), 8 (4x2, rtcIntersect8), 4 (2x2,
  /// rtcIntersect4) or 1 (rtcIntersect1 per pixel). 16 measured fastest on AVX-512 (bench README).
  int packet = 16;
  /// Cast only the pixels that can show a tracked object: those inside the image rectangle of
  /// some tracked shape's bounding sphere (the whole image when one straddles the camera's plane;
  /// none for a shape wholly behind it).
  /// The tracked objects' pixel counts, visibility and surface centroids are exactly those of the
  /// whole image; every other object's pixel count is 0. Needs store_images off.
  bool tracked_pixels_only = false;
};

/// Throws ige::UsageError naming the field (and --noise-cm for the noise) when a value is out of
/// range.
void validate(const VisionConfig& cfg);

/// Per-env cameras, images, visibility and perceived positions over a scene's shapes.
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

  /// Reads the shapes of envs [env_begin, env_end), moves what moved, casts every pixel and updates
  /// images, visibility and perceived positions. Draws 3 normals per tracked object and env from
  /// `rngs[env]` (indexed by env, size >= env_end) whether or not the object is visible, so the
  /// streams advance the same way in every episode. Call from a system fused per env range.
  void update(int env_begin, int env_end, std::span<Pcg32> rngs);
  /// update() of the single env `env`, drawing from `rng` (that env's stream).
  void update_env(int env, Pcg32& rng);
  /// update() over all envs, split over the executor's threads.
  void update_all(Executor& exec, std::span<Pcg32> rngs);
  /// Forgets what env `env` has seen (call when the env resets).
  void reset_env(int env);

  int num_envs() const { return num_envs_; }
  const VisionConfig& config() const { return cfg_; }
  const Camera& camera(int env) const { return cameras_[static_cast<size_t>(env)]; }
  /// Changes env `env`'s camera; its image size must stay the configured one.
  void set_camera(int env, const Camera& cam);

  /// Object names (index = object id) and the id of `name`, or -1.
  const std::vector<std::string>& object_names() const { return names_; }
  int object_id(const std::string& name) const;
  /// Object ids whose visibility and positions are computed, in the order of config().tracked.
  const std::vector<uint16_t>& tracked() const { return tracked_; }

  /// Pixels of `object` in env's last id image (any object id, tracked or not; 0 for an untracked
  /// one with VisionConfig::tracked_pixels_only).
  uint32_t pixel_count(int env, int object) const;
  /// pixel_count >= min_pixels after the last update.
  bool visible(int env, int object) const { return pixel_count(env, object) >= min_pixels_u(); }
  /// The object's anchor (its first shape in the env's shape list, at the configured offset in
  /// that shape's frame; see VisionConfig::anchors) plus
  /// N(0, noise_cm) noise on each axis, drawn at the last update. Tracked objects only (asserts).
  Eigen::Vector3f perceived_position(int env, int object) const;
  /// The perceived position of the last update in which the object was visible (since the last
  /// reset_env), and whether there was one.
  Eigen::Vector3f last_seen_position(int env, int object) const;
  bool ever_seen(int env, int object) const;
  /// Mean of the world points where the camera's rays hit the object (its visible surface, an
  /// estimate from the depth image without noise), NaN when no pixel shows it. Tracked only.
  Eigen::Vector3f surface_centroid(int env, int object) const;

  /// Row-major width x height images of the last update (empty when store_images is off):
  /// object id per pixel (kNoObject for background) and depth along the view axis in metres
  /// (+infinity for background).
  std::span<const uint16_t> id_image(int env) const;
  std::span<const float> depth_image(int env) const;

  /// Rays cast so far, over all envs.
  uint64_t rays_cast() const;
  /// A hash over every env's images, pixel counts and perceived positions, in env order.
  uint64_t state_hash() const;
  /// Bytes this system holds per env: its buffers plus the Embree memory of the per-env scenes
  /// (measured with Embree's memory monitor); the shared prototypes are counted once, divided.
  double bytes_per_env() const;

 private:
  struct Impl;  // Embree handles, kept out of this header
  uint32_t min_pixels_u() const { return static_cast<uint32_t>(cfg_.min_pixels); }
  size_t tracked_slot(int object) const;

  const SceneGeometry& geometry_;
  int num_envs_;
  VisionConfig cfg_;
  std::vector<std::string> names_;
  std::vector<uint16_t> tracked_;
  std::vector<int16_t> slot_of_object_;  // object id -> index in tracked_, or -1
  std::vector<float> anchor_offset_;     // [tracked][3]
  std::vector<Camera> cameras_;
  size_t pixels_ = 0;
  // Per env, flat: [env * num_objects + object] etc.
  std::vector<uint32_t> counts_;
  std::vector<float> perceived_, last_seen_, centroid_;  // [env][tracked][3]
  std::vector<uint8_t> seen_;                            // [env][tracked]
  std::vector<uint16_t> ids_;
  std::vector<float> depth_;
  std::vector<uint64_t> rays_;  // per env, so ranges never share a counter
  std::unique_ptr<Impl> impl_;
};

/// An id image as colours for people to look at: each object id its own hue (golden-ratio steps
/// round the colour wheel, so neighbouring ids differ), background black; RGBA, rows as given.
void colour_ids(std::span<const uint16_t> ids, std::vector<uint8_t>& rgba);

}  // namespace ige::vision
