#pragma once
/// A camera: where the eye is, what it looks at and how it projects. The one camera type of the
/// tree: vision casts its rays through it and render draws its frames through it, so a vision
/// image and a rendered frame of the same camera and size line up pixel for pixel. Plain data (a
/// command line or a scene builds one); the image size belongs to whoever takes the picture
/// (VisionConfig, the Renderer's frame).
#include <Eigen/Core>
#include <cstdint>

namespace ige {

struct Camera {
  enum class Projection : uint8_t { kPerspective, kOrthographic };
  Projection projection = Projection::kPerspective;
  float eye[3] = {2.0f, -2.0f, 1.5f};  ///< metres, world frame
  float target[3] = {0, 0, 0};         ///< the point at the image centre
  float up[3] = {0, 0, 1};             ///< world direction that points up in the image
  float fov_y_deg = 45.0f;             ///< perspective: vertical field of view, (0, 180)
  /// Orthographic: half the visible width and height around the target (view units); they need
  /// not match the image's aspect, so a grid can fill a frame of any shape.
  float ortho_half_width = 1.0f, ortho_half_height = 1.0f;
  /// What the camera sees lies between these depths along the view direction (metres): render's
  /// clip planes, the range of vision's rays.
  float near_plane = 0.01f, far_plane = 100.0f;
};

/// The view's orthonormal basis: `forward` from the eye to the target, `right` and `up` as they
/// point in the image. An up hint along the view is replaced by world z (world y for a view along
/// z), so the basis is always defined.
void camera_basis(const Camera& c, Eigen::Vector3f& forward, Eigen::Vector3f& right,
                  Eigen::Vector3f& up);

}  // namespace ige
