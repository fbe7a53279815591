#pragma once
/// Views for offscreen frames: a camera (engine/camera.hpp) with its light and the backdrop drawn
/// with the scene, and the helpers that frame a grid from above or a set of shapes in perspective.
#include <span>
#include <string>
#include <vector>

#include "engine/camera.hpp"
#include "engine/geometry.hpp"

namespace ige::render {

/// Directional light plus ambient, per pixel: colour * (ambient + key * max(0, n.key_dir) * lit +
/// head * max(0, n.to_eye)) + specular * max(0, n.h)^48 * lit, clamped to 1, where lit (0..1) is
/// 0 in the key light's shadow. The head light (from the eye) keeps faces turned from the key
/// light readable. With key_dir pointing at the eye, no specular and no shadows, faces facing the
/// eye get exactly their colour.
struct Lighting {
  float key_dir[3] = {0.35f, -0.45f, 0.82f};  ///< towards the light, world frame (normalised)
  float ambient = 0.3f, key = 0.55f, head = 0.15f;
  float specular = 0.18f;  ///< Blinn-Phong highlight of the key light
  bool shadows = true;     ///< the key light casts shadows (a shadow map)
  /// 4x MSAA (when the GL has it): smooth edges, but on llvmpipe about 3x the draw time of a
  /// 640 x 480 ROMAN frame (bench/README.md, Rendering); off by default, `ige render --aa true`.
  bool antialias = false;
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
  /// Render-side shapes drawn with the scene's (vision and physics never see them): the lab's
  /// floor under a 3-D scene, so the frame shows the room instead of empty background; a grid
  /// world's grid lines and the ring that marks its goal.
  std::vector<ShapeInstance> backdrop;
  /// A grid world: the grid's cells are unit squares [0, grid_cols] x [0, grid_rows] (0: none).
  int grid_cols = 0, grid_rows = 0;
};

/// The default view of a scene from its shapes alone (no scene code needed):
///  - a grid world (there are kGridCell shapes): straight down on the bounds of the kGridCell,
///    kHazard and kGoal shapes, with square cells (the grid centred, the rest background), lit
///    from the eye so every cell shows exactly its colour, no shadows and no anti-aliasing (cell
///    borders fall on pixel borders); grid lines between the cells where cells are at least 6
///    pixels wide in a frame `height_px` rows high (0: none), and a gold ring around the goal;
///  - otherwise: a perspective view from the behind-left of the actor, above, of the workspace
///    (kActor, kTaskObject and kGoal shapes; every shape when there are none of those), all in
///    frame, over a floor.
View default_view(std::span<const ShapeInstance> shapes, float aspect, int height_px = 0);

/// The camera presets of `ige render --camera`: "default" (default_view), "front" (facing the
/// actor from the workspace's far side), "side" (from the actor's left), "top" (straight down);
/// each frames the workspace as default_view does. Throws UsageError naming --camera for another
/// name ("robot", the robot's own camera, is the app's: it needs the scene's vision camera).
View preset_view(const std::string& name, std::span<const ShapeInstance> shapes, float aspect,
                 int height_px = 0);

/// The column-major 4x4 view-projection matrix of `c` for an image of aspect width / height.
void view_projection(const Camera& c, float aspect, float out[16]);

}  // namespace ige::render
