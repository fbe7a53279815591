#pragma once
/// The lab's shapes as data for vision and render (engine/geometry.hpp): every primitive of every
/// body at the body's pose, read from the env's "bodies" table, so neither system sees Bullet.
#include "engine/geometry.hpp"
#include "engine/world.hpp"
#include "scenes/roman/lab.hpp"

namespace ige::roman {

class LabGeometry final : public SceneGeometry {
 public:
  /// `lab` and `world` must outlive it; `bodies` is the physics' "bodies" table (Pose per body).
  LabGeometry(const Lab& lab, const World& world, TableId bodies, int num_bodies);
  void shapes(int env, std::vector<ShapeInstance>& out) const override;
  /// As shapes(), but the Panda drawn closer to the real arm than its collision cylinders: a
  /// rounded housing on every joint axis and capsule links along the arm's real offsets (the
  /// kinematic chain's joint origins), white with dark wrist, flange and fingers.
  void visual_shapes(int env, std::vector<ShapeInstance>& out) const override;
  std::vector<std::string> object_names() const override;

 private:
  struct Visual {
    physics::Primitive prim;
    float rgb[3];
  };
  void emit(int env, bool visual, std::vector<ShapeInstance>& out) const;
  std::vector<std::vector<Visual>> visual_;  ///< per body: its drawn shapes (empty: the prims)
  const Lab& lab_;
  const World& world_;
  TableId bodies_;
  int num_bodies_;
};

}  // namespace ige::roman
