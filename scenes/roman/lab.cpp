#include "scenes/roman/lab.hpp"

#include <cmath>

#include "engine/error.hpp"

namespace ige::roman {

using physics::JointType;
using physics::LinkSpec;
using physics::MultiBodySpec;
using physics::Primitive;
using physics::RigidBodySpec;
using physics::ShapeKind;

const char* object_name(int obj) {
  static const char* kNames[kNumObjects] = {
      "table",   "robot", "drawer",      "drawer_handle", "box",      "box_cover", "vial",
      "cabinet", "door",  "door_handle", "rack",          "conveyor", "button",    "scenery"};
  return obj >= 0 && obj < kNumObjects ? kNames[obj] : "?";
}

const char* perceived_name(int p) {
  return object_name(kPerceivedObject[p]);
}

namespace {

// A primitive and the object it belongs to.
struct Part {
  Primitive prim;
  uint16_t obj;
};

Part box(uint16_t obj, float cx, float cy, float cz, float hx, float hy, float hz) {
  Part p{};
  p.obj = obj;
  p.prim.kind = ShapeKind::kBox;
  p.prim.size[0] = hx;
  p.prim.size[1] = hy;
  p.prim.size[2] = hz;
  p.prim.pos[0] = cx;
  p.prim.pos[1] = cy;
  p.prim.pos[2] = cz;
  return p;
}

// A cylinder along local z, or along x / y when `along` is 'x' / 'y'.
Part cylinder(uint16_t obj, float cx, float cy, float cz, float r, float half, char along = 'z') {
  Part p = box(obj, cx, cy, cz, r, r, half);
  p.prim.kind = ShapeKind::kCylinder;
  const float s = std::sqrt(0.5f);
  if (along == 'x') {  // z -> x: +90 degrees about y
    p.prim.quat[1] = s;
    p.prim.quat[3] = s;
  } else if (along == 'y') {  // z -> y: -90 degrees about x
    p.prim.quat[0] = -s;
    p.prim.quat[3] = s;
  }
  return p;
}

void split(const std::vector<Part>& parts, std::vector<Primitive>& prims,
           std::vector<uint16_t>& objs) {
  prims.clear();
  objs.clear();
  for (const auto& p : parts) {
    prims.push_back(p.prim);
    objs.push_back(p.obj);
  }
}

// Inertia of a solid box of half extents h and mass m (principal, about its centre).
void box_inertia(float m, float hx, float hy, float hz, float out[3]) {
  out[0] = m / 3.0f * (hy * hy + hz * hz);
  out[1] = m / 3.0f * (hx * hx + hz * hz);
  out[2] = m / 3.0f * (hx * hx + hy * hy);
}

}  // namespace

Lab build_lab(const MultiBodySpec& panda_in) {
  namespace L = layout;
  Lab lab;
  lab.arm = ArmModel(panda_in);
  auto& spec = lab.spec;
  // Objects a skill let go of settle within a few tenths of a second; 0.3 s at rest (Bullet's
  // own default: 2 s) lets them sleep soon after (measured: 2.2x decisions/s, bench/README.md).
  spec.sleep_after_s = 0.3f;
  std::vector<std::vector<Part>> body_parts;  // in PhysicsWorlds body order

  // The Panda: shapes from its URDF, all of object "robot".
  MultiBodySpec panda = panda_in;
  panda.name = "panda";
  {
    std::vector<Part> parts;
    for (const auto& p : panda.base_shapes) parts.push_back({p, kObjRobot});
    body_parts.push_back(parts);
    for (auto& l : panda.links) {
      parts.clear();
      for (const auto& p : l.shapes) parts.push_back({p, kObjRobot});
      body_parts.push_back(parts);
      l.friction = 1.0f;
    }
  }
  // In the kinematic arm model, the hand, the fingers and the forearm's last three links stall
  // the arm where they meet the furniture (the chest's top plate over a shut drawer, the cabinet's
  // walls, a door against its stop), as they would stop the dynamic arm; the links nearer the
  // base never reach it.
  panda.links[static_cast<size_t>(lab.arm.hand_link)].stops_at_static = true;
  for (int f : lab.arm.finger_link) panda.links[static_cast<size_t>(f)].stops_at_static = true;
  for (int j = 4; j < 7; ++j)
    panda.links[static_cast<size_t>(lab.arm.joint_link[static_cast<size_t>(j)])].stops_at_static =
        true;
  spec.multibodies.push_back(panda);
  lab.panda = 0;

  // The drawer: a chest (fixed base) with an open front face and a top plate that keeps the hand
  // out while it is shut; the drawer link carries the box and the handle.
  {
    MultiBodySpec mb;
    mb.name = "drawer";
    mb.can_sleep = true;
    mb.base_pos[0] = L::kDrawerOrigin[0];
    mb.base_pos[1] = L::kDrawerOrigin[1];
    std::vector<Part> chest = {
        box(kObjDrawer, 0, 0, L::kChestTop + 0.005f, 0.12f, 0.13f, 0.005f),
        box(kObjDrawer, -0.115f, 0, 0.07f, 0.005f, 0.13f, 0.07f),
        box(kObjDrawer, 0.115f, 0, 0.07f, 0.005f, 0.13f, 0.07f),
        box(kObjDrawer, 0, 0.125f, 0.07f, 0.12f, 0.005f, 0.07f),
    };
    const float bx = L::kBoxLocal[0], by = L::kBoxLocal[1], wi = L::kBoxInner;
    const float wh = (L::kBoxWallTop - 0.015f) / 2, wz = 0.015f + wh;
    std::vector<Part> drawer = {
        box(kObjDrawer, 0, 0, 0.01f, 0.1f, 0.12f, 0.005f),
        box(kObjDrawer, 0, -0.13f, 0.0725f, 0.115f, 0.005f, 0.0675f),  // clear of the table
        box(kObjDrawer, 0, 0.115f, 0.04f, 0.1f, 0.005f, 0.04f),
        box(kObjBox, bx - wi - 0.0025f, by, wz, 0.0025f, wi + 0.005f, wh),
        box(kObjBox, bx + wi + 0.0025f, by, wz, 0.0025f, wi + 0.005f, wh),
        box(kObjBox, bx, by - wi - 0.0025f, wz, wi + 0.005f, 0.0025f, wh),
        box(kObjBox, bx, by + wi + 0.0025f, wz, wi + 0.005f, 0.0025f, wh),
        // The box's insert: a low collar that keeps the vial upright while the drawer moves.
        box(kObjBox, bx - 0.0195f, by, 0.03f, 0.0025f, 0.022f, 0.015f),
        box(kObjBox, bx + 0.0195f, by, 0.03f, 0.0025f, 0.022f, 0.015f),
        box(kObjBox, bx, by - 0.0195f, 0.03f, 0.017f, 0.0025f, 0.015f),
        box(kObjBox, bx, by + 0.0195f, 0.03f, 0.017f, 0.0025f, 0.015f),
        cylinder(kObjDrawerHandle, L::kDrawerHandleLocal[0], L::kDrawerHandleLocal[1],
                 L::kDrawerHandleLocal[2], 0.008f, 0.04f, 'x'),
        box(kObjDrawerHandle, -0.035f, -0.1675f, L::kDrawerHandleLocal[2], 0.005f, 0.0325f, 0.005f),
        box(kObjDrawerHandle, 0.035f, -0.1675f, L::kDrawerHandleLocal[2], 0.005f, 0.0325f, 0.005f),
    };
    std::vector<uint16_t> dummy;
    split(chest, mb.base_shapes, dummy);
    LinkSpec l;
    l.name = "drawer";
    l.joint = JointType::kPrismatic;
    l.axis[0] = 0;
    l.axis[1] = -1;
    l.axis[2] = 0;
    l.lower = 0;
    l.upper = L::kDrawerTravel;
    l.max_effort = 4.0f;  // a zero-velocity motor of 4 N: the drawer's sliding friction
    l.mass = 1.0f;
    l.com[2] = 0.04f;
    box_inertia(1.0f, 0.1f, 0.12f, 0.05f, l.inertia);
    split(drawer, l.shapes, dummy);
    l.friction = 0.6f;
    mb.links.push_back(l);
    spec.multibodies.push_back(mb);
    body_parts.push_back(chest);
    body_parts.push_back(drawer);
  }
  lab.drawer = 1;

  // The cabinet: roofed, open towards +y, closed by a door on a vertical hinge at its far corner.
  {
    MultiBodySpec mb;
    mb.name = "cabinet";
    mb.can_sleep = true;
    const float cx = (L::kCabinetX[0] + L::kCabinetX[1]) / 2;
    const float cy = (L::kCabinetY[0] + L::kCabinetY[1]) / 2;
    const float hy = (L::kCabinetY[1] - L::kCabinetY[0]) / 2;
    std::vector<Part> cab = {
        box(kObjCabinet, cx, cy, 0.495f, 0.14f, hy, 0.005f),
        box(kObjCabinet, L::kCabinetX[0] - 0.005f, cy, 0.245f, 0.005f, hy, 0.245f),
        box(kObjCabinet, L::kCabinetX[1] + 0.005f, cy, 0.245f, 0.005f, hy, 0.245f),
        box(kObjCabinet, cx, L::kCabinetY[0] - 0.005f, 0.245f, 0.14f, 0.005f, 0.245f),
    };
    std::vector<uint16_t> dummy;
    split(cab, mb.base_shapes, dummy);
    const float* h = L::kDoorHandleLocal;
    std::vector<Part> door = {
        box(kObjDoor, -0.14f, 0, 0.26f, 0.14f, 0.005f, 0.23f),  // 3 cm above the table
        cylinder(kObjDoorHandle, h[0], h[1], h[2], 0.008f, 0.07f),
        box(kObjDoorHandle, h[0], 0.035f, h[2] - 0.06f, 0.005f, 0.03f, 0.005f),
    };
    LinkSpec l;
    l.name = "door";
    l.joint = JointType::kRevolute;
    l.axis[2] = -1;
    l.origin_pos[0] = L::kHinge[0];
    l.origin_pos[1] = L::kHinge[1];
    l.lower = 0;
    l.upper = L::kDoorOpen;
    l.max_effort = 3.0f;  // hinge friction, N m
    l.mass = 1.5f;
    l.com[0] = -0.14f;
    l.com[2] = 0.26f;
    box_inertia(1.5f, 0.14f, 0.005f, 0.245f, l.inertia);
    split(door, l.shapes, dummy);
    mb.links.push_back(l);
    spec.multibodies.push_back(mb);
    body_parts.push_back(cab);
    body_parts.push_back(door);
  }
  lab.door = 2;

  // The button: a housing and a spring-loaded cap on a prismatic joint (spring in the scene).
  {
    MultiBodySpec mb;
    mb.name = "button";
    mb.can_sleep = true;
    mb.base_pos[0] = L::kButton[0];
    mb.base_pos[1] = L::kButton[1];
    std::vector<Part> housing = {cylinder(kObjButton, 0, 0, 0.01f, 0.035f, 0.01f)};
    std::vector<Part> cap = {cylinder(kObjButton, 0, 0, L::kButtonCapTop - 0.008f, 0.022f, 0.008f)};
    std::vector<uint16_t> dummy;
    split(housing, mb.base_shapes, dummy);
    LinkSpec l;
    l.name = "button_cap";
    l.joint = JointType::kPrismatic;
    l.axis[2] = -1;
    l.lower = 0;
    l.upper = L::kButtonTravel;
    l.mass = 0.02f;
    l.com[2] = L::kButtonCapTop - 0.008f;
    box_inertia(0.02f, 0.022f, 0.022f, 0.008f, l.inertia);
    split(cap, l.shapes, dummy);
    mb.links.push_back(l);
    spec.multibodies.push_back(mb);
    body_parts.push_back(housing);
    body_parts.push_back(cap);
  }
  lab.button = 3;

  // Loose objects.
  auto rigid = [&](const char* name, float mass, const float pos[3], std::vector<Part> parts,
                   float friction) {
    RigidBodySpec r;
    r.name = name;
    r.mass = mass;
    for (int k = 0; k < 3; ++k) r.pos[k] = pos[k];
    std::vector<uint16_t> dummy;
    split(parts, r.shapes, dummy);
    r.friction = friction;
    r.can_sleep = true;
    spec.bodies.push_back(r);
    body_parts.push_back(std::move(parts));
    return static_cast<int>(spec.bodies.size()) - 1;
  };
  {
    const float z = L::kBoxWallTop + L::kCoverThick;
    const float pos[3] = {L::kDrawerOrigin[0] + L::kBoxLocal[0],
                          L::kDrawerOrigin[1] + L::kBoxLocal[1], z};
    lab.cover_rb = rigid("cover", 0.1f, pos,
                         {box(kObjBoxCover, 0, 0, 0, L::kCoverHalf, L::kCoverHalf, L::kCoverThick),
                          box(kObjBoxCover, 0, 0, L::kKnobZ, 0.012f, 0.012f, 0.015f)},
                         0.8f);
  }
  {
    const float pos[3] = {L::kDrawerOrigin[0] + L::kBoxLocal[0],
                          L::kDrawerOrigin[1] + L::kBoxLocal[1], 0.015f + L::kVialHalf + 0.001f};
    lab.vial_rb =
        rigid("vial", 0.03f, pos,
              {box(kObjVial, 0, 0, 0, L::kVialRadius, L::kVialRadius, L::kVialHalf)}, 0.9f);
  }
  {
    const float hx = L::kRackHole[0], hy = L::kRackHole[1];
    lab.rack_rb =
        rigid("rack", 0.2f, L::kRackStart,
              {box(kObjRack, 0, 0, 0, 0.045f, 0.05f, 0.005f),
               box(kObjRack, hx - 0.0195f, hy, 0.025f, 0.0025f, 0.022f, 0.02f),
               box(kObjRack, hx + 0.0195f, hy, 0.025f, 0.0025f, 0.022f, 0.02f),
               box(kObjRack, hx, hy - 0.0195f, 0.025f, 0.017f, 0.0025f, 0.02f),
               box(kObjRack, hx, hy + 0.0195f, 0.025f, 0.017f, 0.0025f, 0.02f),
               box(kObjRack, L::kRackPost[0], L::kRackPost[1], 0.06f, 0.006f, 0.006f, 0.055f),
               box(kObjRack, L::kRackRailX + 0.004f, 0, 0.025f, 0.004f, 0.05f, 0.02f)},
              0.5f);
  }
  // Static: the table, the conveyor belt (flush with the table top), a lab machine and a shelf.
  {
    const float zero[3] = {0, 0, 0};
    rigid("table", 0, zero, {box(kObjTable, 0.35f, 0, -0.02f, 0.65f, 0.8f, 0.02f)}, 0.5f);
    const float* b = L::kBelt;
    rigid("conveyor", 0, zero,
          // The belt's top a hair under the table top, so a pushed rack cannot catch on its edge.
          {box(kObjConveyor, (b[0] + b[1]) / 2, (b[2] + b[3]) / 2, -0.0047f, (b[1] - b[0]) / 2,
               (b[3] - b[2]) / 2, 0.0045f),
           box(kObjConveyor, (b[0] + b[1]) / 2, b[2] - 0.01f, 0.01f, (b[1] - b[0]) / 2, 0.005f,
               0.01f),
           box(kObjConveyor, (b[0] + b[1]) / 2, b[3] + 0.01f, 0.01f, (b[1] - b[0]) / 2, 0.005f,
               0.01f)},
          0.5f);
    rigid("scenery", 0, zero,
          {box(kObjScenery, -0.15f, 0.62f, 0.15f, 0.12f, 0.1f, 0.15f),
           box(kObjScenery, -0.15f, -0.65f, 0.3f, 0.15f, 0.08f, 0.3f)},
          0.5f);
  }

  // Per-body tables for geometry().
  for (auto& parts : body_parts) {
    std::vector<Primitive> prims;
    std::vector<uint16_t> objs;
    split(parts, prims, objs);
    lab.body_prims.push_back(prims);
    lab.body_objects.push_back(objs);
  }
  // Dynamic bodies: multibody links (not the fixed bases, except the robot's) and massive rigids.
  size_t k = 0;
  for (size_t m = 0; m < spec.multibodies.size(); ++m) {
    lab.body_dynamic.push_back(0);
    ++k;
    for (size_t l = 0; l < spec.multibodies[m].links.size(); ++l, ++k)
      lab.body_dynamic.push_back(1);
  }
  for (const auto& r : spec.bodies) lab.body_dynamic.push_back(r.mass > 0 ? 1 : 0);
  IGE_ASSERT(lab.body_dynamic.size() == lab.body_prims.size(), "one entry per body");
  return lab;
}

}  // namespace ige::roman
