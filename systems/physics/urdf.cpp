// URDF -> MultiBodySpec with urdfdom (Debian's liburdfdom-dev).
#include <urdf_parser/urdf_parser.h>
#include <utf8cpp/utf8.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>

#include "engine/durable_file.hpp"
#include "engine/error.hpp"
#include "systems/physics/physics.hpp"

namespace ige::physics {
namespace {

void put_pose(const urdf::Pose& p, float pos[3], float quat[4]) {
  pos[0] = static_cast<float>(p.position.x);
  pos[1] = static_cast<float>(p.position.y);
  pos[2] = static_cast<float>(p.position.z);
  quat[0] = static_cast<float>(p.rotation.x);
  quat[1] = static_cast<float>(p.rotation.y);
  quat[2] = static_cast<float>(p.rotation.z);
  quat[3] = static_cast<float>(p.rotation.w);
}

std::vector<Primitive> shapes_of(const urdf::Link& link, const std::string& path) {
  std::vector<Primitive> out;
  for (const auto& c : link.collision_array) {
    if (!c || !c->geometry) continue;
    Primitive p;
    put_pose(c->origin, p.pos, p.quat);
    switch (c->geometry->type) {
      case urdf::Geometry::BOX: {
        const auto& b = static_cast<const urdf::Box&>(*c->geometry);
        p.kind = ShapeKind::kBox;
        p.size[0] = static_cast<float>(b.dim.x / 2);
        p.size[1] = static_cast<float>(b.dim.y / 2);
        p.size[2] = static_cast<float>(b.dim.z / 2);
        break;
      }
      case urdf::Geometry::CYLINDER: {
        const auto& cy = static_cast<const urdf::Cylinder&>(*c->geometry);
        p.kind = ShapeKind::kCylinder;
        p.size[0] = p.size[1] = static_cast<float>(cy.radius);
        p.size[2] = static_cast<float>(cy.length / 2);
        break;
      }
      case urdf::Geometry::SPHERE: {
        const auto& s = static_cast<const urdf::Sphere&>(*c->geometry);
        p.kind = ShapeKind::kSphere;
        p.size[0] = p.size[1] = p.size[2] = static_cast<float>(s.radius);
        break;
      }
      default:
        throw UsageError("--urdf: " + path + ": link '" + link.name +
                         "' has a mesh collision; only box, cylinder and sphere are supported");
    }
    out.push_back(p);
  }
  return out;
}

// Where `s` stops being UTF-8 text without NUL bytes (utfcpp's check), or npos. TinyXML 2.6.2
// (Debian's, under urdfdom) skips a multi-byte character by its lead byte alone, so a lead byte
// at the end of the text steps past the terminating NUL and reads beyond the buffer (fuzz_urdf
// found it).
size_t first_bad_utf8(const std::string& s) {
  const size_t bad = static_cast<size_t>(utf8::find_invalid(s.begin(), s.end()) - s.begin());
  return std::min(s.find('\0'), bad == s.size() ? std::string::npos : bad);
}

}  // namespace

MultiBodySpec load_urdf(const std::string& path) {
  std::string xml;
  if (!read_whole_file(path, xml)) throw UsageError("--urdf: cannot read '" + path + "'");
  return parse_urdf(xml, path);
}

MultiBodySpec parse_urdf(const std::string& xml, const std::string& path) {
  if (const size_t at = first_bad_utf8(xml); at != std::string::npos)
    throw UsageError("--urdf: '" + path + "' is not UTF-8 text (byte " + std::to_string(at) +
                     "): save it as UTF-8 XML");
  urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
  if (!model || !model->getRoot())
    throw UsageError("--urdf: '" + path + "' does not parse as a URDF robot");
  MultiBodySpec spec;
  spec.name = model->getName();
  spec.fixed_base = true;
  const urdf::Link& root = *model->getRoot();
  spec.base_shapes = shapes_of(root, path);
  if (root.inertial) {
    spec.base_mass = static_cast<float>(root.inertial->mass);
    spec.base_com[0] = static_cast<float>(root.inertial->origin.position.x);
    spec.base_com[1] = static_cast<float>(root.inertial->origin.position.y);
    spec.base_com[2] = static_cast<float>(root.inertial->origin.position.z);
    spec.base_inertia[0] = static_cast<float>(root.inertial->ixx);
    spec.base_inertia[1] = static_cast<float>(root.inertial->iyy);
    spec.base_inertia[2] = static_cast<float>(root.inertial->izz);
  }
  // Depth-first from the root, so parents come before children.
  std::function<void(const urdf::Link&, int)> visit = [&](const urdf::Link& parent, int pidx) {
    for (const auto& child : parent.child_links) {
      const urdf::Joint& j = *child->parent_joint;
      LinkSpec l;
      l.name = child->name;
      l.parent = pidx;
      switch (j.type) {
        case urdf::Joint::REVOLUTE:
        case urdf::Joint::CONTINUOUS:
          l.joint = JointType::kRevolute;
          break;
        case urdf::Joint::PRISMATIC:
          l.joint = JointType::kPrismatic;
          break;
        case urdf::Joint::FIXED:
          l.joint = JointType::kFixed;
          break;
        default:
          throw UsageError("--urdf: " + path + ": joint '" + j.name +
                           "' is not revolute, continuous, prismatic or fixed");
      }
      put_pose(j.parent_to_joint_origin_transform, l.origin_pos, l.origin_quat);
      l.axis[0] = static_cast<float>(j.axis.x);
      l.axis[1] = static_cast<float>(j.axis.y);
      l.axis[2] = static_cast<float>(j.axis.z);
      if (j.limits && j.type != urdf::Joint::CONTINUOUS) {
        l.lower = static_cast<float>(j.limits->lower);
        l.upper = static_cast<float>(j.limits->upper);
      }
      if (j.limits) {
        l.max_velocity = static_cast<float>(j.limits->velocity);
        l.max_effort = static_cast<float>(j.limits->effort);
      }
      if (child->inertial) {
        const auto& in = *child->inertial;
        double r, p, y;
        in.origin.rotation.getRPY(r, p, y);
        if (std::abs(r) + std::abs(p) + std::abs(y) > 1e-9)
          throw UsageError("--urdf: " + path + ": link '" + child->name +
                           "' has a rotated inertial frame; use rpy=\"0 0 0\"");
        l.mass = static_cast<float>(in.mass);
        l.com[0] = static_cast<float>(in.origin.position.x);
        l.com[1] = static_cast<float>(in.origin.position.y);
        l.com[2] = static_cast<float>(in.origin.position.z);
        l.inertia[0] = static_cast<float>(in.ixx);
        l.inertia[1] = static_cast<float>(in.iyy);
        l.inertia[2] = static_cast<float>(in.izz);
      }
      if (l.mass <= 0)
        throw UsageError("--urdf: " + path + ": link '" + child->name + "' needs a mass > 0");
      l.shapes = shapes_of(*child, path);
      spec.links.push_back(std::move(l));
      visit(*child, static_cast<int>(spec.links.size()) - 1);
    }
  };
  visit(root, -1);
  return spec;
}

}  // namespace ige::physics
