#pragma once
/// Vision's ray caster (internal to systems/vision): one env's primary rays through its camera
/// into its Embree scene, in packets over pixel tiles, recording per pixel the object hit and its
/// depth and per object its pixel count; optionally only the pixels that can show a tracked
/// object.
#include <embree3/rtcore.h>

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/camera.hpp"
#include "engine/geometry.hpp"

namespace ige::vision {

/// What one env's pass needs, gathered once so the tile loop reads plain locals.
struct Frame {
  RTCScene scene = nullptr;
  const ShapeInstance* shapes = nullptr;  ///< the env's shapes, in the scene's instance order
  int width = 0, height = 0;
  float near = 0, far = 0;  ///< the rays' range along the view
  Eigen::Vector3f org, fwd, right, up;
  float sx = 0, sy = 0;     ///< image-plane half extents: tan(fov / 2) * aspect, tan(fov / 2)
  uint16_t* ids = nullptr;  ///< null: no images kept
  float* depth = nullptr;
  uint32_t* counts = nullptr;  ///< per object id, zeroed by the caller
  /// Pixel rectangles {x0, y0, x1, y1} (inclusive) to cast; null: the whole image.
  const int* rects = nullptr;
  int num_rects = 0;
};

/// The frame of camera `c` over a `width` x `height` image (scene, shapes and buffers unset).
Frame frame_of(const Camera& c, int width, int height);

/// Direction of pixel (px, py)'s centre ray (forward component 1).
inline Eigen::Vector3f pixel_dir(const Frame& f, int px, int py) {
  const float u =
      (2.0f * (static_cast<float>(px) + 0.5f) / static_cast<float>(f.width) - 1.0f) * f.sx;
  const float v =
      (1.0f - 2.0f * (static_cast<float>(py) + 0.5f) / static_cast<float>(f.height)) * f.sy;
  return f.fwd + u * f.right + v * f.up;
}

/// The pixel rectangles that can show one of `shapes` whose object is marked in `tracked` (by
/// object id), into `rects`: the image rectangle of each such shape's bounding sphere. False
/// when one straddles the camera's plane (then any pixel may show it: cast the whole image).
bool tracked_rects(const Frame& f, const std::vector<ShapeInstance>& shapes,
                   const std::vector<uint8_t>& tracked, std::vector<int>& rects);

/// Casts the frame's pixels (those in its rectangles, when it has them) with `packet` rays per
/// Embree call (16, 8, 4 or 1) and records them. Returns the rays cast.
uint64_t cast(const Frame& f, int packet);

}  // namespace ige::vision
