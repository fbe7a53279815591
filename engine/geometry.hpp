#pragma once
/// Scene geometry as data, for the systems that look at a scene from outside its physics:
/// vision (Embree rays) and render (OSMesa frames). The shape vocabulary (ShapeKind) is the one
/// the physics builds its bodies from too, so a scene passes a primitive's kind on unconverted. A
/// scene that has a 3-D (or drawable) form offers a SceneGeometry (a VecEnv capability,
/// engine/capabilities.hpp); each env instance lists its shapes as primitives with world poses.
/// Static shapes keep the same `object` id and size in every env, so a consumer can build one
/// prototype per shape and instance it per env.
#include <cstdint>
#include <string>
#include <vector>

namespace ige {

/// The primitive shapes, with what their three sizes mean (metres, in the shape's own frame).
enum class ShapeKind : uint8_t {
  kBox,       ///< size = half extents (x, y, z)
  kSphere,    ///< size[0] = radius
  kCapsule,   ///< size[0] = radius, size[2] = half length of the axis (local z)
  kCylinder,  ///< size[0] = radius, size[2] = half height (local z)
};

struct ShapeInstance {
  /// The shape's role, in no scene's words: what a camera frames and vision tracks.
  enum class Category : uint8_t {
    kScenery,     ///< background: walls, machines, the floor
    kSupport,     ///< what the task stands on (a table)
    kActor,       ///< what the policy moves (a robot's links, a grid agent)
    kTaskObject,  ///< what the task is about (vision tracks these)
    kGoal,        ///< where the task ends well
    kHazard,      ///< where it ends badly (a grid's traps)
    kGridCell,    ///< a cell of a grid world (the renderer frames grids from above)
  };
  ShapeKind kind = ShapeKind::kBox;
  Category category = Category::kScenery;
  uint16_t object = 0;           ///< id of the object this shape belongs to (unique in its env)
  bool dynamic = false;          ///< moves during an episode
  float size[3] = {0, 0, 0};     ///< metres; see ShapeKind
  float pos[3] = {0, 0, 0};      ///< world position, metres
  float quat[4] = {0, 0, 0, 1};  ///< world orientation, unit quaternion (x, y, z, w)
  float rgb[3] = {0.8f, 0.8f, 0.8f};  ///< display colour in [0, 1]
};

class SceneGeometry {
 public:
  virtual ~SceneGeometry() = default;
  /// Every shape of env `env` in world coordinates, static ones included, in a stable order.
  virtual void shapes(int env, std::vector<ShapeInstance>& out) const = 0;
  /// The shapes to draw (render, not vision): by default shapes(); a scene may draw an object in
  /// more detail than its collision primitives (ROMAN's Panda: rounded housings and links).
  virtual void visual_shapes(int env, std::vector<ShapeInstance>& out) const { shapes(env, out); }
  /// Names of the object ids (index = ShapeInstance::object).
  virtual std::vector<std::string> object_names() const = 0;
};

}  // namespace ige
