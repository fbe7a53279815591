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

namespace {

physics::Primitive capsule_between(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float r) {
  physics::Primitive p;
  p.kind = ShapeKind::kCapsule;
  const Eigen::Vector3f d = b - a;
  p.size[0] = r;
  p.size[2] = 0.5f * d.norm();
  const Eigen::Vector3f c = 0.5f * (a + b);
  for (int i = 0; i < 3; ++i) p.pos[i] = c[i];
  Eigen::Quaternionf q =
      Eigen::Quaternionf::FromTwoVectors(Eigen::Vector3f::UnitZ(), d.normalized());
  p.quat[0] = q.x(), p.quat[1] = q.y(), p.quat[2] = q.z(), p.quat[3] = q.w();
  return p;
}

physics::Primitive along_z(ShapeKind kind, float r, float half, float z = 0) {
  physics::Primitive p;
  p.kind = kind;
  p.size[0] = r;
  p.size[2] = half;
  p.pos[2] = z;
  return p;
}

}  // namespace

LabGeometry::LabGeometry(const Lab& lab, const World& world, TableId bodies, int num_bodies)
    : lab_(lab), world_(world), bodies_(bodies), num_bodies_(num_bodies) {
  // The Panda's bodies: the base (body 0), then its links in URDF order (bodies 1..).
  visual_.resize(lab_.body_prims.size());
  const physics::MultiBodySpec& arm = lab_.spec.multibodies[static_cast<size_t>(lab_.panda)];
  const float white[3] = {0.94f, 0.94f, 0.96f}, dark[3] = {0.16f, 0.17f, 0.19f},
              grey[3] = {0.55f, 0.56f, 0.6f};
  auto add = [&](size_t body, const physics::Primitive& p, const float rgb[3]) {
    if (body >= visual_.size()) return;
    Visual v{p, {rgb[0], rgb[1], rgb[2]}};
    visual_[body].push_back(v);
  };
  // Per link (by name): the housing's radius and half length on the joint axis, and the radius of
  // the link's arm segment to its child's origin. Sizes from the Panda's datasheet drawings.
  struct Look {
    const char* name;
    float housing_r, housing_half, bone_r;
  };
  const Look looks[] = {
      {"panda_link1", 0.054f, 0.04f, 0.052f}, {"panda_link2", 0.054f, 0.052f, 0.05f},
      {"panda_link3", 0.05f, 0.036f, 0.048f}, {"panda_link4", 0.05f, 0.048f, 0.045f},
      {"panda_link5", 0.045f, 0.03f, 0.042f}, {"panda_link6", 0.043f, 0.045f, 0.04f},
      {"panda_link7", 0.038f, 0.016f, 0.036f}};
  auto look_of = [&](const std::string& name) -> const Look* {
    for (const Look& l : looks)
      if (name == l.name) return &l;
    return nullptr;
  };
  // The base: a dark foot and a white column up to the first joint's origin.
  add(0, along_z(ShapeKind::kCylinder, 0.1f, 0.012f, 0.012f), dark);
  for (size_t i = 0; i < arm.links.size(); ++i) {
    const physics::LinkSpec& l = arm.links[i];
    const size_t body = 1 + i;
    const size_t parent_body = l.parent < 0 ? 0 : 1 + static_cast<size_t>(l.parent);
    const Look* parent_look =
        l.parent < 0 ? nullptr : look_of(arm.links[static_cast<size_t>(l.parent)].name);
    const float bone_r = l.parent < 0 ? 0.06f : parent_look ? parent_look->bone_r : 0.0f;
    // The segment from the parent's origin to this link's: first along the parent's x (the DH
    // offset a), then to the origin (the DH length d), as the real arm's links run.
    const Eigen::Vector3f o(l.origin_pos[0], l.origin_pos[1], l.origin_pos[2]);
    const Eigen::Vector3f mid(o.x(), 0.0f, 0.0f);
    if (bone_r > 0 && l.joint == physics::JointType::kRevolute) {
      const float* rgb = parent_body == 7 ? dark : white;  // link7 (body 7) is the dark wrist
      if (mid.norm() > 1e-3f)
        add(parent_body, capsule_between(Eigen::Vector3f::Zero(), mid, bone_r), rgb);
      if ((o - mid).norm() > 1e-3f) add(parent_body, capsule_between(mid, o, bone_r), rgb);
    }
    if (const Look* lk = look_of(l.name)) {
      add(body, along_z(ShapeKind::kCapsule, lk->housing_r, lk->housing_half),
          l.name == "panda_link7" ? dark : white);
      if (l.name == "panda_link7") {  // the flange the hand sits on
        add(body, along_z(ShapeKind::kCylinder, 0.034f, 0.012f, 0.095f), grey);
      }
    } else if (l.name == "panda_hand") {
      // The hand: a rounded white body across the fingers' travel, on a short dark neck.
      physics::Primitive body_box;
      body_box.kind = ShapeKind::kBox;
      body_box.size[0] = 0.022f, body_box.size[1] = 0.085f, body_box.size[2] = 0.022f;
      body_box.pos[2] = 0.034f;
      add(body, body_box, white);
      physics::Primitive across = capsule_between(Eigen::Vector3f(0, -0.085f, 0.034f),
                                                  Eigen::Vector3f(0, 0.085f, 0.034f), 0.022f);
      add(body, across, white);
      add(body, along_z(ShapeKind::kCylinder, 0.03f, 0.006f, 0.006f), dark);
    } else {
      // Fingers (and any other link): their collision shapes, dark.
      for (const physics::Primitive& p : l.shapes) add(body, p, dark);
    }
  }
}

void LabGeometry::shapes(int env, std::vector<ShapeInstance>& out) const {
  emit(env, false, out);
}

void LabGeometry::visual_shapes(int env, std::vector<ShapeInstance>& out) const {
  emit(env, true, out);
}

void LabGeometry::emit(int env, bool visual, std::vector<ShapeInstance>& out) const {
  out.clear();
  const comp::Pose* poses = world_.column<comp::Pose>(bodies_).data() +
                            static_cast<size_t>(env) * static_cast<size_t>(num_bodies_);
  auto push = [&](const Eigen::Quaternionf& bq, const Eigen::Vector3f& bt,
                  const physics::Primitive& p, uint16_t object, bool dynamic, const float* rgb) {
    ShapeInstance s;
    s.kind = p.kind;  // one shape vocabulary: the physics primitive's kind is the drawn one
    s.object = object;
    s.category = category(s.object);
    s.dynamic = dynamic;
    for (int i = 0; i < 3; ++i) s.size[i] = p.size[i];
    Eigen::Vector3f wp = bt + bq * Eigen::Vector3f(p.pos[0], p.pos[1], p.pos[2]);
    Eigen::Quaternionf wq = bq * Eigen::Quaternionf(p.quat[3], p.quat[0], p.quat[1], p.quat[2]);
    for (int i = 0; i < 3; ++i) s.pos[i] = wp[i];
    s.quat[0] = wq.x();
    s.quat[1] = wq.y();
    s.quat[2] = wq.z();
    s.quat[3] = wq.w();
    if (rgb)
      for (int i = 0; i < 3; ++i) s.rgb[i] = rgb[i];
    else
      colour(s.object, s.rgb);
    out.push_back(s);
  };
  for (size_t b = 0; b < lab_.body_prims.size(); ++b) {
    const comp::Pose& bp = poses[b];
    Eigen::Quaternionf bq(bp.quat[3], bp.quat[0], bp.quat[1], bp.quat[2]);
    Eigen::Vector3f bt(bp.pos[0], bp.pos[1], bp.pos[2]);
    const bool dynamic = lab_.body_dynamic[b] != 0;
    if (visual && !visual_[b].empty()) {
      for (const Visual& v : visual_[b]) push(bq, bt, v.prim, kObjRobot, dynamic, v.rgb);
      continue;
    }
    if (visual && !lab_.body_objects[b].empty() && lab_.body_objects[b][0] == kObjRobot) continue;
    for (size_t k = 0; k < lab_.body_prims[b].size(); ++k)
      push(bq, bt, lab_.body_prims[b][k], lab_.body_objects[b][k], dynamic, nullptr);
  }
}

std::vector<std::string> LabGeometry::object_names() const {
  std::vector<std::string> n;
  for (int i = 0; i < kNumObjects; ++i) n.emplace_back(object_name(i));
  return n;
}

}  // namespace ige::roman
