#pragma once
/// Cameras for offscreen frames: where the eye is, what it looks at, and how it projects. Plain
/// data, so a command line or a scene can build one; helpers frame a grid from above or a set of
/// shapes in perspective.
#include <span>
#include <vector>

#include "engine/geometry.hpp"

namespace ige::render {

struct Camera {
  enum class Projection { kPerspective, kOrthographic };
  Projection projection = Projection::kPerspective;
  float eye[3] = {2.0f, -2.0f, 1.5f};  ///< metres, world frame
  float target[3] = {0, 0, 0};         ///< the point at the image centre
  float up[3] = {0, 0, 1};             ///< world direction that points up in the image
  float fov_y_deg = 45.0f;             ///< perspective: vertical field of view, (0, 180)
  /// Orthographic: half the visible width and height around the target (view units); they need
  /// not match the image's aspect, so a grid can fill a frame of any shape.
  float ortho_half_width = 1.0f, ortho_half_height = 1.0f;
  float near_plane = 0.01f, far_plane = 100.0f;  ///< clip distances along the view direction
};

/// Directional light plus ambient: colour * min(1, ambient + key * max(0, n.key_dir) +
/// head * max(0, n.to_eye)). The head light (from the eye) keeps faces turned from the key light
/// readable. With key_dir pointing at the eye, faces facing the eye get exactly their colour.
struct Lighting {
  float key_dir[3] = {0.35f, -0.45f, 0.82f};  ///< towards the light, world frame (normalised)
  float ambient = 0.3f, key = 0.55f, head = 0.15f;
};

/// World-axis-aligned bounds of shapes (exact for boxes, spheres, cylinders and capsules).
struct Bounds {
  float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  bool empty = true;
};

/// Bounds of the shapes whose category is in `categories` (all shapes when it is empty).
Bounds bounds_of(std::span<const ShapeInstance> shapes,
                 std::span<const ShapeInstance::Category> categories = {});

/// Looks straight down (-z) on the rectangle [x0, x1] x [y0, y1] with +y up in the image, so the
/// rectangle fills the frame exactly whatever the image's aspect. `z_top` is above every shape.
Camera top_down(float x0, float y0, float x1, float y1, float z_top = 10.0f);

/// A perspective camera looking at the centre of `b` from direction `from_dir` (towards the eye),
/// as near as it can be with every corner of the bounds inside a frame of aspect width / height.
Camera frame_bounds(const Bounds& b, const float from_dir[3], float fov_y_deg, float aspect);

/// A camera and the light that goes with it.
struct View {
  Camera camera;
  Lighting lighting;
  /// A floor to draw under a 3-D scene (the lab's floor, a table height under the lowest shape),
  /// so the frame shows the room instead of empty background; none for grid worlds.
  std::vector<ShapeInstance> floor;
};

/// The default view of a scene from its shapes alone (no scene code needed):
///  - a grid world (there are kGridCell shapes): straight down on the bounds of the kGridCell,
///    kHazard and kGoal shapes, filling the frame, lit from the eye so every cell shows exactly
///    its colour;
///  - otherwise: a perspective view from the behind-left of the actor, above, of the workspace
///    (kActor, kTaskObject and kGoal shapes; every shape when there are none of those), all in
///    frame.
View default_view(std::span<const ShapeInstance> shapes, float aspect);

/// The column-major 4x4 view-projection matrix of `c` for an image of aspect width / height.
void view_projection(const Camera& c, float aspect, float out[16]);

}  // namespace ige::render
