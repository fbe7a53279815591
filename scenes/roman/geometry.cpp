#include "scenes/roman/geometry.hpp"

#include <Eigen/Geometry>

#include "components/physics.hpp"

namespace ige::roman {
namespace {

ShapeInstance::Category category(uint16_t obj) {
  switch (obj) {
    case kObjRobot:
      return ShapeInstance::Category::kActor;
    case kObjTable:
      return ShapeInstance::Category::kSupport;
    case kObjVial:
    case kObjRack:
    case kObjDrawerHandle:
    case kObjBoxCover:
    case kObjDoorHandle:
    case kObjButton:
      return ShapeInstance::Category::kTaskObject;
    case kObjConveyor:
      return ShapeInstance::Category::kGoal;
    default:
      return ShapeInstance::Category::kScenery;
  }
}

void colour(uint16_t obj, float rgb[3]) {
  static const float kRgb[kNumObjects][3] = {
      {0.55f, 0.42f, 0.30f}, {0.92f, 0.92f, 0.95f}, {0.35f, 0.45f, 0.60f}, {0.85f, 0.70f, 0.20f},
      {0.60f, 0.35f, 0.20f}, {0.20f, 0.60f, 0.30f}, {0.30f, 0.70f, 0.95f}, {0.50f, 0.50f, 0.55f},
      {0.65f, 0.55f, 0.45f}, {0.90f, 0.60f, 0.10f}, {0.80f, 0.20f, 0.20f}, {0.15f, 0.15f, 0.15f},
      {0.95f, 0.10f, 0.10f}, {0.60f, 0.60f, 0.60f}};
  for (int i = 0; i < 3; ++i) rgb[i] = kRgb[obj][i];
}

}  // namespace

LabGeometry::LabGeometry(const Lab& lab, const World& world, TableId bodies, int num_bodies)
    : lab_(lab), world_(world), bodies_(bodies), num_bodies_(num_bodies) {}

void LabGeometry::shapes(int env, std::vector<ShapeInstance>& out) const {
  out.clear();
  const comp::Pose* poses = world_.column<comp::Pose>(bodies_).data() +
                            static_cast<size_t>(env) * static_cast<size_t>(num_bodies_);
  for (size_t b = 0; b < lab_.body_prims.size(); ++b) {
    const comp::Pose& bp = poses[b];
    Eigen::Quaternionf bq(bp.quat[3], bp.quat[0], bp.quat[1], bp.quat[2]);
    Eigen::Vector3f bt(bp.pos[0], bp.pos[1], bp.pos[2]);
    for (size_t k = 0; k < lab_.body_prims[b].size(); ++k) {
      const physics::Primitive& p = lab_.body_prims[b][k];
      ShapeInstance s;
      s.kind = static_cast<ShapeInstance::Kind>(p.kind);
      s.object = lab_.body_objects[b][k];
      s.category = category(s.object);
      s.dynamic = lab_.body_dynamic[b] != 0;
      for (int i = 0; i < 3; ++i) s.size[i] = p.size[i];
      Eigen::Vector3f wp = bt + bq * Eigen::Vector3f(p.pos[0], p.pos[1], p.pos[2]);
      Eigen::Quaternionf wq = bq * Eigen::Quaternionf(p.quat[3], p.quat[0], p.quat[1], p.quat[2]);
      for (int i = 0; i < 3; ++i) s.pos[i] = wp[i];
      s.quat[0] = wq.x();
      s.quat[1] = wq.y();
      s.quat[2] = wq.z();
      s.quat[3] = wq.w();
      colour(s.object, s.rgb);
      out.push_back(s);
    }
  }
}

std::vector<std::string> LabGeometry::object_names() const {
  std::vector<std::string> n;
  for (int i = 0; i < kNumObjects; ++i) n.emplace_back(object_name(i));
  return n;
}

}  // namespace ige::roman
