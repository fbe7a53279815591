// The physics system's kinematic multibodies (MultiBodySpec::kinematic): a toy gantry hand on
// x / y / z slides and a yaw joint, with two force-limited fingers, against the same hand
// simulated dynamically; a drawer, a spring button and loose boxes stay dynamic.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "engine/executor.hpp"
#include "systems/physics/physics.hpp"

using namespace ige;
using physics::JointType;
using physics::LinkSpec;
using physics::MultiBodySpec;
using physics::PhysicsWorlds;
using physics::Primitive;
using physics::RigidBodySpec;
using physics::ShapeKind;
using physics::WorldSpec;

namespace {

comp::Grasp grasp(int holder, int object, const float pivot[3], float max_force) {
  return comp::Grasp{holder, object, {pivot[0], pivot[1], pivot[2]}, max_force, 0};
}

Primitive box_prim(float hx, float hy, float hz, float x = 0, float y = 0, float z = 0) {
  return {ShapeKind::kBox, {hx, hy, hz}, {x, y, z}, {0, 0, 0, 1}};
}

LinkSpec link(const char* name, int parent, JointType j, float ax, float ay, float az) {
  LinkSpec l;
  l.name = name;
  l.parent = parent;
  l.joint = j;
  l.axis[0] = ax;
  l.axis[1] = ay;
  l.axis[2] = az;
  l.mass = 1;
  l.inertia[0] = l.inertia[1] = l.inertia[2] = 0.01f;
  return l;
}

// Links of the toy hand (multibody 0).
enum { kX, kY, kZ, kYaw, kHand, kLeft, kRight, kNumLinks };
// Rigid bodies: the ground, then a box.
enum { kGround, kBox };
// Multibodies after the hand.
enum { kDrawer = 1, kButton = 2 };

MultiBodySpec hand_spec(bool kinematic) {
  MultiBodySpec mb;
  mb.name = "hand";
  mb.kinematic = kinematic;
  for (int i = 0; i < 3; ++i) {
    LinkSpec l = link(i == 0   ? "x"
                      : i == 1 ? "y"
                               : "z",
                      i - 1, JointType::kPrismatic, i == 0, i == 1, i == 2);
    l.lower = -0.5f;
    l.upper = 0.5f;
    l.max_velocity = 1;
    l.max_effort = 800;
    // Bullet solves a dynamic link's motor only in its collider's island: a small sphere high
    // above the lab, where it touches nothing.
    l.shapes.push_back({ShapeKind::kSphere, {0.01f, 0, 0}, {0, 0, 0.8f}, {0, 0, 0, 1}});
    mb.links.push_back(l);
  }
  mb.links[kZ].origin_pos[2] = 0.3f;  // the palm 30 cm up at q = 0
  LinkSpec yaw = link("yaw", kZ, JointType::kRevolute, 0, 0, 1);
  yaw.lower = -3;
  yaw.upper = 3;
  yaw.max_velocity = 2;
  yaw.max_effort = 50;
  yaw.shapes.push_back({ShapeKind::kSphere, {0.01f, 0, 0}, {0, 0, 0.5f}, {0, 0, 0, 1}});
  mb.links.push_back(yaw);
  LinkSpec hand = link("hand", kYaw, JointType::kFixed, 0, 0, 1);
  hand.mass = 0.5f;
  hand.shapes.push_back(box_prim(0.02f, 0.07f, 0.01f));
  mb.links.push_back(hand);
  // Fingers below the palm; q opens them along +-y, their inner faces at y = +-q.
  for (int side = 0; side < 2; ++side) {
    LinkSpec f = link(side == 0 ? "left" : "right", kHand, JointType::kPrismatic, 0,
                      side == 0 ? 1.0f : -1.0f, 0);
    f.origin_pos[2] = -0.01f;
    f.lower = 0;
    f.upper = 0.04f;
    f.max_velocity = 0.2f;
    f.max_effort = 20;
    f.mass = 0.05f;
    f.inertia[0] = f.inertia[1] = f.inertia[2] = 1e-5f;
    f.shapes.push_back(box_prim(0.01f, 0.005f, 0.03f, 0, side == 0 ? 0.005f : -0.005f, -0.03f));
    mb.links.push_back(f);
  }
  return mb;
}

// The hand, a drawer (a link sliding along -y from a fixed chest), a spring button, the ground
// and a 4 cm box on it.
WorldSpec lab_spec(bool kinematic, float box_mass = 0.1f) {
  WorldSpec w;
  w.multibodies.push_back(hand_spec(kinematic));
  MultiBodySpec drawer;
  drawer.name = "drawer";
  drawer.can_sleep = true;
  drawer.base_pos[0] = 0.5f;
  drawer.base_shapes.push_back(box_prim(0.05f, 0.05f, 0.05f, 0, 0.2f, 0.3f));
  LinkSpec slide = link("drawer", -1, JointType::kPrismatic, 0, -1, 0);
  slide.lower = 0;
  slide.upper = 0.2f;
  slide.max_effort = 4;  // sliding friction
  slide.shapes.push_back(box_prim(0.05f, 0.05f, 0.02f, 0, 0, 0.2f));
  drawer.links.push_back(slide);
  w.multibodies.push_back(drawer);
  MultiBodySpec button;
  button.name = "button";
  button.can_sleep = true;
  button.base_pos[0] = -0.3f;
  button.base_shapes.push_back(box_prim(0.03f, 0.03f, 0.01f, 0, 0, 0.01f));
  LinkSpec cap = link("cap", -1, JointType::kPrismatic, 0, 0, -1);
  cap.lower = 0;
  cap.upper = 0.012f;
  cap.mass = 0.02f;
  cap.inertia[0] = cap.inertia[1] = cap.inertia[2] = 1e-5f;
  cap.shapes.push_back(box_prim(0.02f, 0.02f, 0.008f, 0, 0, 0.03f));
  button.links.push_back(cap);
  w.multibodies.push_back(button);
  RigidBodySpec ground;
  ground.shapes.push_back(box_prim(1, 1, 0.05f, 0, 0, -0.05f));
  w.bodies.push_back(ground);
  RigidBodySpec box;
  box.mass = box_mass;
  box.pos[2] = 0.02f;
  box.can_sleep = true;
  box.shapes.push_back(box_prim(0.02f, 0.02f, 0.02f));
  w.bodies.push_back(box);
  return w;
}

struct Lab {
  PhysicsWorlds w;
  std::vector<comp::Pose> poses;
  std::vector<comp::JointState> joints;
  Lab(const WorldSpec& spec, int envs = 1)
      : w(spec, envs),
        poses(static_cast<size_t>(w.num_bodies())),
        joints(static_cast<size_t>(w.num_joints())) {}
  int joint(int link) const { return w.joint_index(0, link); }
  int body(int link) const { return w.body_index(0, link); }
  int box() const { return w.rigid_body_index(kBox); }
  // Palm at (x, y, z), fingers open, at rest.
  void place(int env, float x, float y, float z) {
    w.set_joint_position(env, joint(kX), x);
    w.set_joint_position(env, joint(kY), y);
    w.set_joint_position(env, joint(kZ), z - 0.3f);
    w.set_joint_position(env, joint(kLeft), 0.04f);
    w.set_joint_position(env, joint(kRight), 0.04f);
    w.sync_transforms(env);
  }
  void velocity(int env, int link, float v) { w.set_joint_velocity_target(env, joint(link), v); }
  void steps(int env, int n) {
    for (int k = 0; k < n; ++k) w.step(env);
    w.read_poses(env, poses.data());
    w.read_joints(env, joints.data());
  }
  const comp::Pose& pose(int body) const { return poses[static_cast<size_t>(body)]; }
  const comp::JointState& js(int link) const { return joints[static_cast<size_t>(joint(link))]; }
  // Fingers closed on the box for 0.3 s and stopped there; then a rigid grasp of it (150 N) at
  // the palm's height above the box centre. Returns attach()'s answer.
  bool close_and_grasp(int env) {
    velocity(env, kLeft, -0.1f);
    velocity(env, kRight, -0.1f);
    steps(env, 300);
    velocity(env, kLeft, 0);
    velocity(env, kRight, 0);
    const float pivot[3] = {0, 0, 0.03f};
    return w.attach(env, grasp(body(kHand), box(), pivot, 150));
  }
};

// What a wrist sensor feels of the held body (0 with nothing held).
float held_force(const Lab& lab) {
  return lab.w.support_force(0, lab.w.grasp(0).object, lab.w.grasp(0).holder);
}

std::string mode_name(bool kinematic) {
  return kinematic ? "kinematic" : "dynamic";
}

}  // namespace

TEST_CASE("kinematic joints integrate their velocity targets, clamped to max_velocity and limits") {
  Lab lab(lab_spec(true));
  lab.place(0, 0, 0, 0.3f);
  lab.velocity(0, kYaw, 1.0f);
  lab.velocity(0, kX, 5.0f);  // above max_velocity 1 m/s
  lab.steps(0, 100);
  CHECK(lab.js(kYaw).q == doctest::Approx(0.1f).epsilon(1e-4));
  CHECK(lab.js(kYaw).qd == doctest::Approx(1.0f).epsilon(1e-3));
  CHECK(lab.js(kX).q == doctest::Approx(0.1f).epsilon(1e-4));
  CHECK(lab.js(kX).qd == doctest::Approx(1.0f).epsilon(1e-3));
  // The link frames follow: the palm is where the joints say (ideal kinematics).
  CHECK(lab.pose(lab.body(kHand)).pos[0] == doctest::Approx(0.1f).epsilon(1e-4));
  CHECK(lab.pose(lab.body(kHand)).quat[2] == doctest::Approx(std::sin(0.05f)).epsilon(1e-3));
  // At a limit the joint stops and reports qd = 0.
  lab.velocity(0, kLeft, 0.2f);
  lab.steps(0, 50);
  CHECK(lab.js(kLeft).q == doctest::Approx(0.04f));
  CHECK(lab.js(kLeft).qd == 0.0f);
  lab.steps(0, 400);
  CHECK(lab.js(kX).q == doctest::Approx(0.5f));
  CHECK(lab.js(kX).qd == 0.0f);
  // add_joint_force on a kinematic joint does nothing.
  lab.velocity(0, kX, 0);
  lab.w.add_joint_force(0, lab.joint(kX), -1000);
  lab.steps(0, 10);
  CHECK(lab.js(kX).q == doctest::Approx(0.5f));
}

TEST_CASE("a kinematic multibody has the dynamic one's indices, link frames and restore_initial") {
  Lab kin(lab_spec(true)), dyn(lab_spec(false));
  CHECK(kin.w.num_bodies() == dyn.w.num_bodies());
  CHECK(kin.w.num_joints() == dyn.w.num_joints());
  CHECK(kin.w.body_index(kDrawer, 0) == dyn.w.body_index(kDrawer, 0));
  CHECK(kin.w.joint_index(kButton, 0) == dyn.w.joint_index(kButton, 0));
  for (Lab* l : {&kin, &dyn}) {
    l->place(0, 0.1f, -0.05f, 0.25f);
    l->w.set_joint_position(0, l->joint(kYaw), 0.7f);
    l->w.sync_transforms(0);
    l->steps(0, 0);
  }
  for (int link : {kX, kY, kZ, kYaw, kHand, kLeft, kRight}) {
    const comp::Pose &a = kin.pose(kin.body(link)), &b = dyn.pose(dyn.body(link));
    for (int i = 0; i < 3; ++i) CHECK(a.pos[i] == doctest::Approx(b.pos[i]).epsilon(1e-6));
    for (int i = 0; i < 4; ++i) CHECK(a.quat[i] == doctest::Approx(b.quat[i]).epsilon(1e-6));
  }
  CHECK(kin.js(kYaw).q == doctest::Approx(0.7f));
  CHECK(kin.js(kYaw).qd == 0.0f);
  // restore_initial: back to a fresh world's state, bit for bit.
  Lab fresh(lab_spec(true));
  fresh.steps(0, 0);
  kin.velocity(0, kX, 0.3f);
  kin.steps(0, 100);
  kin.w.restore_initial(0);
  kin.steps(0, 0);
  CHECK(std::memcmp(kin.poses.data(), fresh.poses.data(), kin.poses.size() * sizeof(comp::Pose)) ==
        0);
  kin.steps(0, 10);  // targets cleared: the hand holds still
  CHECK(kin.js(kX).q == 0.0f);
}

TEST_CASE("a hand moving into a free box pushes it, in both modes") {
  for (bool kinematic : {true, false}) {
    CAPTURE(mode_name(kinematic));
    Lab lab(lab_spec(kinematic));
    lab.place(0, -0.1f, 0, 0.09f);  // fingers (2 cm wide along x) reach down to z = 0.02
    lab.w.set_joint_position(0, lab.joint(kLeft), 0);  // closed: in front of the box
    lab.w.set_joint_position(0, lab.joint(kRight), 0);
    lab.w.sync_transforms(0);
    lab.velocity(0, kX, 0.1f);
    lab.steps(0, 1000);  // palm to x = 0; the fingers' front at 0.01 pushes the box's back
    const float box_x = lab.pose(lab.box()).pos[0];
    CHECK(box_x > 0.025f);
    CHECK(box_x < 0.04f);
    CHECK(lab.w.touching(0, lab.body(kLeft), lab.box()));
  }
}

TEST_CASE("closing force-limited kinematic fingers stop on the box they squeeze") {
  Lab lab(lab_spec(true));
  lab.place(0, 0, 0, 0.09f);
  lab.velocity(0, kLeft, -0.1f);
  lab.velocity(0, kRight, -0.1f);
  lab.steps(0, 600);  // enough to close fully (0.4 s) if nothing stopped them
  // Both pads on the box's faces (y = +-0.02), neither through it.
  CHECK(lab.js(kLeft).q == doctest::Approx(0.02f).epsilon(0.1));
  CHECK(lab.js(kRight).q == doctest::Approx(0.02f).epsilon(0.1));
  CHECK(lab.w.touching(0, lab.body(kLeft), lab.box()));
  CHECK(lab.w.touching(0, lab.body(kRight), lab.box()));
  CHECK(std::abs(lab.pose(lab.box()).pos[1]) < 0.003f);
  CHECK(lab.pose(lab.box()).pos[2] == doctest::Approx(0.02f).epsilon(0.1));
  // Squeezed, not crushed: the contact force is of the order of the fingers' effort.
  float f = 0;
  for (int k = 0; k < 100; ++k) {
    lab.steps(0, 1);
    f += lab.w.contact_force(0, lab.body(kLeft)) / 100;
  }
  MESSAGE("mean squeeze force ", f);
  CHECK(f > 5.0f);
  CHECK(f < 80.0f);  // the stop-and-back-off chatter overshoots the effort
  // Opening is not blocked by the squeeze.
  lab.velocity(0, kLeft, 0.1f);
  lab.steps(0, 100);
  CHECK(lab.js(kLeft).q > 0.025f);
}

TEST_CASE("a grasped box follows the hand and falls when released, in both modes") {
  for (bool kinematic : {true, false}) {
    CAPTURE(mode_name(kinematic));
    Lab lab(lab_spec(kinematic));
    lab.place(0, 0, 0, 0.09f);
    lab.velocity(0, kLeft, -0.1f);
    lab.velocity(0, kRight, -0.1f);
    lab.steps(0, 300);
    REQUIRE(lab.w.touching(0, lab.body(kLeft), lab.box()));
    REQUIRE(lab.w.touching(0, lab.body(kRight), lab.box()));
    const float pivot[3] = {0, 0, 0.03f};
    REQUIRE(lab.w.attach(0, grasp(lab.body(kHand), lab.box(), pivot, 150)));
    CHECK_FALSE(lab.w.attach(0, grasp(lab.body(kHand), lab.box(), pivot, 150)));
    CHECK(lab.w.grasp(0).object == lab.box());
    lab.velocity(0, kZ, 0.2f);
    lab.velocity(0, kX, 0.1f);
    lab.steps(0, 500);  // 10 cm up, 5 cm along x
    lab.velocity(0, kZ, 0);
    lab.velocity(0, kX, 0);
    lab.steps(0, 100);
    CHECK(lab.pose(lab.box()).pos[2] == doctest::Approx(0.12f).epsilon(0.05));
    CHECK(lab.pose(lab.box()).pos[0] == doctest::Approx(0.05f).epsilon(0.1));
    lab.w.detach(0);
    CHECK(lab.w.grasp(0).object == -1);
    lab.velocity(0, kLeft, 0.1f);
    lab.velocity(0, kRight, 0.1f);
    lab.steps(0, 800);
    CHECK(lab.pose(lab.box()).pos[2] == doctest::Approx(0.02f).epsilon(0.1));
  }
}

TEST_CASE("a held box feels what it is set down on (support_force), not its holder") {
  for (bool kinematic : {true, false}) {
    CAPTURE(mode_name(kinematic));
    Lab lab(lab_spec(kinematic, 0.5f));
    lab.place(0, 0, 0, 0.09f);
    CHECK(held_force(lab) == 0);  // no grasp
    REQUIRE(lab.close_and_grasp(0));
    lab.velocity(0, kZ, 0.2f);
    lab.steps(0, 300);  // 6 cm up
    lab.velocity(0, kZ, 0);
    lab.steps(0, 100);
    // Carried: nothing but the hand touches it. With a kinematic hand the fingers no longer
    // collide with it (the grasp's constraint carries it), so it sits still between them.
    float carried = 0, dy = 0;
    for (int k = 0; k < 50; ++k) {
      lab.steps(0, 1);
      carried = std::max(carried, std::abs(held_force(lab)));
      dy = std::max(dy, std::abs(lab.pose(lab.box()).pos[1]));
    }
    CHECK(carried < 0.5f);
    CHECK(dy < 0.003f);
    if (kinematic) CHECK_FALSE(lab.w.touching(0, lab.body(kLeft), lab.box()));
    // Released, the fingers collide with it again; grasped again, they stop.
    lab.w.detach(0);
    CHECK(held_force(lab) == 0);
    lab.steps(0, 1);
    CHECK(lab.w.touching(0, lab.body(kLeft), lab.box()));
    const float at[3] = {lab.pose(lab.box()).pos[0], lab.pose(lab.box()).pos[1],
                         lab.pose(lab.box()).pos[2]};
    REQUIRE(lab.w.attach(0, grasp(lab.body(kHand), lab.box(), at, 150)));
    // Set down and pressed on the ground: the ground pushes it up by more than its weight.
    lab.velocity(0, kZ, -0.1f);
    float pressed = 0;
    for (int k = 0; k < 800; ++k) {
      lab.steps(0, 1);
      pressed = std::max(pressed, held_force(lab));
    }
    MESSAGE("support force pressed on the ground ", pressed);
    CHECK(pressed > 0.5f * 9.81f);
    lab.w.detach(0);
    CHECK(held_force(lab) == 0);
  }
}

TEST_CASE("a grasp holds no more than max_force: beyond it the object slips, still attached") {
  for (bool kinematic : {true, false}) {
    CAPTURE(mode_name(kinematic));
    // 49 N of box slips from a 20 N grasp; 15 N of box is held by it once the jerk of the lift
    // (far more than 20 N for a step) is over, so the grasp slipped but did not break.
    struct Case {
      float mass, max_force;
      bool held;
    };
    for (Case c : {Case{5, 20, false}, Case{5, 400, true}, Case{1.5f, 20, true}}) {
      CAPTURE(c.mass);
      CAPTURE(c.max_force);
      Lab lab(lab_spec(kinematic, c.mass));  // fingers left open
      lab.place(0, 0, 0, 0.09f);
      const float pivot[3] = {0, 0, 0.03f};
      REQUIRE(lab.w.attach(0, grasp(lab.body(kHand), lab.box(), pivot, c.max_force)));
      lab.velocity(0, kZ, 0.2f);
      lab.steps(0, 500);  // the palm 10 cm up
      lab.velocity(0, kZ, 0);
      lab.steps(0, 200);
      const float z = lab.pose(lab.box()).pos[2];
      CHECK(lab.w.grasp(0).object == lab.box());
      if (c.held)
        CHECK(z == doctest::Approx(0.12f).epsilon(0.05));
      else
        CHECK(z < 0.05f);  // slipped: it stayed on the ground
    }
  }
}

TEST_CASE("a pivot-grasped drawer link slides when the hand pulls it along its axis") {
  for (bool kinematic : {true, false}) {
    CAPTURE(mode_name(kinematic));
    Lab lab(lab_spec(kinematic));
    lab.steps(0, 2500);            // long enough for the drawer to fall asleep
    lab.place(0, 0.5f, 0, 0.31f);  // fingertips 1 cm above the drawer's top face (z 0.22)
    const float pivot[3] = {0.5f, 0, 0.23f};
    REQUIRE(lab.w.attach(0, grasp(lab.body(kHand), lab.w.body_index(kDrawer, 0), pivot, 150)));
    lab.velocity(0, kY, -0.1f);
    lab.steps(0, 1000);
    const comp::JointState& d = lab.joints[static_cast<size_t>(lab.w.joint_index(kDrawer, 0))];
    CHECK(d.q == doctest::Approx(0.1f).epsilon(0.05));
    // Past its stop the drawer stays at the stop; the grasp slips instead of tearing the chest.
    lab.steps(0, 1500);
    lab.w.read_joints(0, lab.joints.data());
    CHECK(d.q == doctest::Approx(0.2f).epsilon(0.02));
    CHECK(lab.w.grasp(0).object == lab.w.body_index(kDrawer, 0));
  }
}

TEST_CASE("a hand presses a sleeping spring button down and it springs back, in both modes") {
  for (bool kinematic : {true, false}) {
    CAPTURE(mode_name(kinematic));
    Lab lab(lab_spec(kinematic));
    const int bj = lab.w.joint_index(kButton, 0);
    auto run = [&](int n) {  // with the button's spring and preload, as in the lab
      for (int k = 0; k < n; ++k) {
        const comp::JointState& j = lab.joints[static_cast<size_t>(bj)];
        lab.w.add_joint_force(0, bj, -300.0f * (j.q + 0.005f) - 1.0f * j.qd);
        lab.steps(0, 1);
      }
    };
    run(3000);  // the button falls asleep
    CHECK(lab.joints[static_cast<size_t>(bj)].q == 0.0f);
    lab.place(0, -0.3f, 0, 0.13f);  // fingertips 2 cm above the cap's top (0.038)
    lab.velocity(0, kLeft, -0.2f);
    lab.velocity(0, kRight, -0.2f);
    lab.velocity(0, kZ, -0.1f);
    run(330);  // down 3.3 cm: the cap at the bottom of its 12 mm travel
    const float pressed = lab.joints[static_cast<size_t>(bj)].q;
    CHECK(pressed > 0.8f * 0.012f);
    CHECK(pressed < 0.0125f);
    lab.velocity(0, kZ, 0);
    run(2500);  // held down past the sleep timeout
    lab.velocity(0, kZ, 0.1f);
    run(500);
    CHECK(lab.joints[static_cast<size_t>(bj)].q < 0.001f);
  }
}

TEST_CASE("a kinematic world: conveyor velocity, contact force and bytes_per_env") {
  Lab lab(lab_spec(true));
  lab.steps(0, 10);
  CHECK(lab.w.touching(0, lab.w.rigid_body_index(kGround), lab.box()));
  CHECK(lab.w.contact_force(0, lab.box()) == doctest::Approx(0.981f).epsilon(0.2));
  // Kinematic links have no contacts with static bodies (neither could move).
  lab.place(0, 0, 0.5f, 0.05f);  // fingers 4 cm into the ground
  lab.steps(0, 2);
  CHECK_FALSE(lab.w.touching(0, lab.body(kLeft), lab.w.rigid_body_index(kGround)));
  const float v[3] = {0.2f, 0, 0};
  lab.w.set_body_linear_velocity(0, kBox, v);
  lab.steps(0, 1);
  float out[3];
  lab.w.body_linear_velocity(0, kBox, out);
  CHECK(out[0] > 0.15f);
  CHECK(lab.w.bytes_per_env() > 0);
}

TEST_CASE("kinematic worlds are deterministic and independent of the thread count") {
  auto run = [](int threads) {
    PhysicsWorlds w(lab_spec(true), 4);
    std::vector<comp::Pose> all;
    Executor exec(threads);
    exec.parallel_for(4, 1, [&](int b, int e) {
      for (int i = b; i < e; ++i) {
        w.set_joint_position(i, w.joint_index(0, kX), -0.05f);
        w.set_joint_position(i, w.joint_index(0, kZ), -0.21f);
        w.sync_transforms(i);
        w.set_joint_velocity_target(i, w.joint_index(0, kX), 0.05f + 0.02f * i);
        w.set_joint_velocity_target(i, w.joint_index(0, kYaw), 0.3f);
        for (int k = 0; k < 800; ++k) w.step(i);
      }
    });
    for (int e = 0; e < 4; ++e) {
      std::vector<comp::Pose> p(static_cast<size_t>(w.num_bodies()));
      w.read_poses(e, p.data());
      all.insert(all.end(), p.begin(), p.end());
    }
    return all;
  };
  auto a = run(1), b = run(2), c = run(1);
  REQUIRE(a.size() == b.size());
  CHECK(std::memcmp(a.data(), b.data(), a.size() * sizeof(comp::Pose)) == 0);
  CHECK(std::memcmp(a.data(), c.data(), a.size() * sizeof(comp::Pose)) == 0);
  // The box was pushed, and differently in each env.
  const size_t nb = a.size() / 4, box = nb - 1;
  CHECK(a[box].pos[0] > 0.0f);
  CHECK(a[box].pos[0] != a[nb + box].pos[0]);
}

TEST_CASE("kinematic_grasp_collides: the fingers go on touching a body a kinematic hand holds") {
  // The welded grasp (default) stops the fingers colliding with the held box; the ablation keeps
  // their contacts, which then push on it while it is carried.
  for (bool collides : {false, true}) {
    CAPTURE(collides);
    WorldSpec spec = lab_spec(true, 0.5f);
    spec.kinematic_grasp_collides = collides;
    Lab lab(spec);
    lab.place(0, 0, 0, 0.09f);
    REQUIRE(lab.close_and_grasp(0));
    lab.velocity(0, kZ, 0.2f);
    lab.steps(0, 300);  // 6 cm up, carried
    lab.velocity(0, kZ, 0);
    lab.steps(0, 10);
    CHECK(lab.w.grasp(0).object == lab.box());
    CHECK(lab.w.touching(0, lab.body(kLeft), lab.box()) == collides);
  }
}
