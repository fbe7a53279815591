// The physics system: URDF parsing (urdfdom), the multibody built from it, and thread-count
// independence of stepping many worlds.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "systems/physics/physics.hpp"

using namespace ige;

namespace {
std::string panda_urdf() {
  return "assets/panda/panda.urdf";
}

physics::WorldSpec falling_box_world() {
  physics::WorldSpec w;
  physics::RigidBodySpec ground;
  ground.shapes.push_back({physics::ShapeKind::kBox, {1, 1, 0.05f}, {0, 0, -0.05f}, {0, 0, 0, 1}});
  w.bodies.push_back(ground);
  physics::RigidBodySpec box;
  box.mass = 1;
  box.pos[2] = 0.5f;
  box.shapes.push_back({physics::ShapeKind::kBox, {0.05f, 0.05f, 0.05f}, {0, 0, 0}, {0, 0, 0, 1}});
  w.bodies.push_back(box);
  return w;
}
}  // namespace

TEST_CASE(
    "the Panda URDF parses into 7 revolute arm joints, a fixed hand and 2 prismatic fingers") {
  physics::MultiBodySpec p = physics::load_urdf(panda_urdf());
  REQUIRE(p.links.size() == 10);
  int revolute = 0, prismatic = 0, fixed = 0;
  float mass = p.base_mass;
  for (const auto& l : p.links) {
    revolute += l.joint == physics::JointType::kRevolute;
    prismatic += l.joint == physics::JointType::kPrismatic;
    fixed += l.joint == physics::JointType::kFixed;
    mass += l.mass;
    CHECK_FALSE(l.shapes.empty());
  }
  CHECK(revolute == 7);
  CHECK(prismatic == 2);
  CHECK(fixed == 1);
  CHECK(mass == doctest::Approx(19.74).epsilon(0.01));  // arm links 16.3 kg, base, hand, fingers
  // Datasheet limits of joint 4 and joint 6.
  CHECK(p.links[3].lower == doctest::Approx(-3.0718f));
  CHECK(p.links[5].upper == doctest::Approx(3.7525f));
  // Modified DH: joint 5 sits at a = -0.0825, d = 0.384 from joint 4.
  CHECK(p.links[4].origin_pos[0] == doctest::Approx(-0.0825f));
  CHECK(p.links[4].origin_pos[1] == doctest::Approx(0.384f));
}

TEST_CASE("a URDF that does not parse, or does not exist, is a usage error naming --urdf") {
  auto dir = std::filesystem::temp_directory_path() / "ige_test_physics";
  std::filesystem::create_directories(dir);
  auto bad = dir / "bad.urdf";
  std::ofstream(bad) << "<robot name='x'><link name='a'></robot";
  CHECK_THROWS_AS(physics::load_urdf(bad.string()), UsageError);
  try {
    physics::load_urdf((dir / "missing.urdf").string());
    FAIL("no error");
  } catch (const UsageError& e) {
    CHECK(std::string(e.what()).find("--urdf") != std::string::npos);
  }
  auto mesh = dir / "mesh.urdf";
  std::ofstream(mesh) << "<robot name='m'><link name='a'/><joint name='j' type='revolute'>"
                         "<parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
                         "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
                         "<link name='b'><inertial><mass value='1'/><inertia ixx='1' iyy='1' "
                         "izz='1' ixy='0' ixz='0' iyz='0'/></inertial><collision><geometry>"
                         "<mesh filename='x.stl'/></geometry></collision></link></robot>";
  CHECK_THROWS_AS(physics::load_urdf(mesh.string()), UsageError);
}

TEST_CASE("a URDF that is not UTF-8 text is refused before TinyXML reads it") {
  // fuzz_urdf: a multi-byte lead byte at the end made TinyXML 2.6.2 read past the buffer.
  const std::string ok = "<robot name='r'><link name='a'/></robot>";
  CHECK(physics::parse_urdf(ok, "ok.urdf").name == "r");
  for (const std::string& bad :
       {ok + "\xce", ok + "\xce\x41", std::string("<robot name='\xff'/>"),
        ok + std::string(1, '\0'),
        std::string("<robot name='\xed\xa0\x80'/>")}) {  // the last: a UTF-16 surrogate
    try {
      physics::parse_urdf(bad, "bad.urdf");
      FAIL("no error");
    } catch (const UsageError& e) {
      CHECK(std::string(e.what()).find("not UTF-8") != std::string::npos);
    }
  }
  CHECK(physics::parse_urdf("<robot name='r\xc3\xa9'><link name='a'/></robot>", "x").name ==
        "r\xc3\xa9");
}

TEST_CASE("a box falls under gravity and comes to rest on the ground") {
  physics::PhysicsWorlds w(falling_box_world(), 1);
  std::vector<comp::Pose> poses(static_cast<size_t>(w.num_bodies()));
  for (int k = 0; k < 200; ++k) w.step(0);
  w.read_poses(0, poses.data());
  const float z_after_200ms = poses[1].pos[2];
  CHECK(z_after_200ms < 0.5f - 0.5f * 9.81f * 0.2f * 0.2f + 0.01f);  // free fall, ~0.30 m
  for (int k = 0; k < 1500; ++k) w.step(0);
  w.read_poses(0, poses.data());
  CHECK(poses[1].pos[2] == doctest::Approx(0.05f).epsilon(0.05));
  CHECK(w.touching(0, 0, 1));
  CHECK(w.contact_force(0, 1) == doctest::Approx(9.81f).epsilon(0.2));
}

TEST_CASE("a link that does not meet static bodies slides past the ground its joint crosses") {
  // A block on a vertical slider (0 to 1 m down from 0.5 m) over a static ground: it lands on
  // the ground (q about 0.45) unless LinkSpec::meets_static is off, then it falls to the limit.
  for (bool meets : {true, false}) {
    CAPTURE(meets);
    physics::WorldSpec w;
    physics::RigidBodySpec ground;
    ground.shapes.push_back(
        {physics::ShapeKind::kBox, {1, 1, 0.05f}, {0, 0, -0.05f}, {0, 0, 0, 1}});
    w.bodies.push_back(ground);
    physics::MultiBodySpec mb;
    mb.base_pos[2] = 0.5f;
    physics::LinkSpec l;
    l.joint = physics::JointType::kPrismatic;
    l.axis[2] = -1;
    l.lower = 0;
    l.upper = 1;
    l.mass = 1;
    l.inertia[0] = l.inertia[1] = l.inertia[2] = 0.002f;
    l.shapes.push_back({physics::ShapeKind::kBox, {0.05f, 0.05f, 0.05f}, {0, 0, 0}, {0, 0, 0, 1}});
    l.meets_static = meets;
    mb.links.push_back(l);
    w.multibodies.push_back(mb);
    physics::PhysicsWorlds pw(w, 1);
    for (int k = 0; k < 1500; ++k) pw.step(0);
    std::vector<comp::JointState> j(static_cast<size_t>(pw.num_joints()));
    pw.read_joints(0, j.data());
    CHECK(j[0].q == doctest::Approx(meets ? 0.45f : 1.0f).epsilon(0.03));
  }
}

TEST_CASE("worlds stepped from 1 or 2 threads end in the same state") {
  physics::WorldSpec spec = falling_box_world();
  auto run = [&](int threads) {
    physics::PhysicsWorlds w(spec, 6);
    for (int e = 0; e < 6; ++e) {
      float pos[3] = {0.1f * e, 0, 0.3f + 0.05f * e}, q[4] = {0.1f, 0, 0, 0.995f};
      w.set_body_pose(e, 1, pos, q);
    }
    Executor exec(threads);
    exec.parallel_for(6, 1, [&](int b, int e) {
      for (int i = b; i < e; ++i) w.raw_step(i, 300);
    });
    std::vector<comp::Pose> all;
    for (int e = 0; e < 6; ++e) {
      std::vector<comp::Pose> p(static_cast<size_t>(w.num_bodies()));
      w.read_poses(e, p.data());
      all.insert(all.end(), p.begin(), p.end());
    }
    return all;
  };
  auto a = run(1), b = run(2);
  REQUIRE(a.size() == b.size());
  CHECK(std::memcmp(a.data(), b.data(), a.size() * sizeof(comp::Pose)) == 0);
}
