#pragma once
/// The ROMAN lab as data: where everything stands, the physics description built from it and the
/// start states of the task cases (the Panda's kinematics: arm.hpp).
///
/// Frame: the robot's base on the table top at the origin, x forward, z up (metres). The order of
/// the task is physical: the vial stands in a box (inside the drawer, under a loose cover), the
/// drawer slides in a chest whose top plate keeps the hand out while it is shut, and the rack
/// stands in a roofed cabinet behind a hinged door.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "scenes/roman/arm.hpp"
#include "systems/physics/physics.hpp"

namespace ige::roman {

/// Object ids of the lab's shapes (SceneGeometry::object_names order).
enum Obj : uint16_t {
  kObjTable,
  kObjRobot,
  kObjDrawer,
  kObjDrawerHandle,
  kObjBox,
  kObjBoxCover,
  kObjVial,
  kObjCabinet,
  kObjDoor,
  kObjDoorHandle,
  kObjRack,
  kObjConveyor,
  kObjButton,
  kObjScenery,
  kNumObjects
};
const char* object_name(int obj);

/// The six perceived objects (comp::Perception order) and their object ids.
enum Perceived { kPVial, kPRack, kPDrawerHandle, kPBoxCover, kPDoorHandle, kPButton };
inline constexpr Obj kPerceivedObject[6] = {kObjVial,     kObjRack,       kObjDrawerHandle,
                                            kObjBoxCover, kObjDoorHandle, kObjButton};
const char* perceived_name(int p);

/// Numbers of the layout, in one place (metres, radians).
namespace layout {
inline constexpr float kDrawerTravel = 0.20f;  // prismatic, along -y
inline constexpr float kDrawerOrigin[3] = {0.5f, 0.49f, 0.0f};
inline constexpr float kChestFrontY = 0.36f;  // the chest's open face
inline constexpr float kChestTop = 0.14f;
inline constexpr float kBoxLocal[2] = {0.0f, -0.01f};  // box centre in the drawer frame
inline constexpr float kBoxInner = 0.07f;              // half width inside
inline constexpr float kBoxWallTop = 0.09f;
inline constexpr float kDrawerHandleLocal[3] = {0.0f, -0.2f, 0.11f};
inline constexpr float kCoverHalf = 0.08f, kCoverThick = 0.004f;
inline constexpr float kKnobZ = 0.019f;  // knob centre above the cover's centre
inline constexpr float kVialRadius = 0.012f, kVialHalf = 0.035f;
inline constexpr float kUnpack[2] = {0.27f, 0.30f};         // where the cover goes
inline constexpr float kHinge[3] = {0.60f, -0.395f, 0.0f};  // door hinge (axis -z), far corner
inline constexpr float kDoorHandleLocal[3] = {-0.18f, 0.065f, 0.35f};
inline constexpr float kDoorHandleTop = 0.42f;
inline constexpr float kDoorOpen = 1.5707963f;  // fully open
inline constexpr float kCabinetX[2] = {0.33f, 0.59f}, kCabinetY[2] = {-0.61f, -0.40f};
inline constexpr float kRackStart[3] = {0.46f, -0.51f, 0.005f};  // rack frame = base plate centre
inline constexpr float kRackHole[2] = {0.0f, -0.01f};            // holder centre in the rack frame
inline constexpr float kRackPost[3] = {0.0f, 0.035f, 0.10f};     // grasp point in the rack frame
inline constexpr float kRackRailX = -0.045f;                     // back face of the push rail
inline constexpr float kRackLocation[2] = {0.40f, -0.04f};
inline constexpr float kBelt[4] = {0.51f, 0.83f, -0.11f, 0.03f};  // x0, x1, y0, y1, top z = 0
inline constexpr float kPushTarget[2] = {0.58f, -0.04f};
inline constexpr float kBeltSpeed = 0.05f;  // m/s once the button is pressed
inline constexpr float kButton[3] = {0.25f, 0.12f, 0.0f};
inline constexpr float kButtonTravel = 0.012f;
inline constexpr float kButtonCapTop = 0.038f;
inline constexpr float kHandNominal[3] = {0.35f, 0.0f, 0.40f};
inline constexpr float kHandRange[3] = {0.10f, 0.15f, 0.10f};  // +- per axis at reset
inline constexpr float kTcp = 0.1034f;  // hand frame to the tool centre point
}  // namespace layout

/// The lab's physics description plus what the scene needs to know about its bodies.
struct Lab {
  physics::WorldSpec spec;
  ArmModel arm;
  int panda = 0, drawer = 1, door = 2, button = 3;  // multibody indices in spec
  int cover_rb = 0, vial_rb = 1, rack_rb = 2;       // rigid body indices in spec
  /// Per body index (PhysicsWorlds numbering): its primitives, their object ids, whether it moves.
  std::vector<std::vector<physics::Primitive>> body_prims;
  std::vector<std::vector<uint16_t>> body_objects;
  std::vector<uint8_t> body_dynamic;
  std::vector<std::array<float, 3>> body_rgb;
};

/// Builds the lab around the Panda parsed from its URDF.
Lab build_lab(const physics::MultiBodySpec& panda);

}  // namespace ige::roman
