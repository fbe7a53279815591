// Vision against ground truth: a small synthetic scene whose images an analytic ray caster in
// this file predicts (boxes, spheres, capsules, cylinders with their own maths, not vision's).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "systems/vision/vision.hpp"
#include "tests/common/helpers.hpp"

namespace {

using ige::ShapeInstance;
using ige::vision::Camera;
using ige::vision::VisionConfig;
using ige::vision::VisionSystem;
using Kind = ShapeInstance::Kind;
using Cat = ShapeInstance::Category;

enum Obj : uint16_t { kWall, kHidden, kBall, kCube, kCrate, kInside, kRod, kCan, kNumObjects };

ShapeInstance shape(Kind k, Cat c, uint16_t obj, Eigen::Vector3f size, Eigen::Vector3f pos,
                    Eigen::Quaternionf q = Eigen::Quaternionf::Identity(), bool dyn = false) {
  ShapeInstance s;
  s.kind = k, s.category = c, s.object = obj, s.dynamic = dyn;
  for (int i = 0; i < 3; ++i) s.size[i] = size[i], s.pos[i] = pos[i];
  s.quat[0] = q.x(), s.quat[1] = q.y(), s.quat[2] = q.z(), s.quat[3] = q.w();
  return s;
}

// The camera sits at (-4, 0, 0) looking along +x. From it: a wall hides `hidden`; `ball`, `cube`
// (turned 30 degrees about z), `rod` (a capsule lying along y) and `can` (a cylinder) are in the
// open; `inside` is shut in `crate`, a hollow box of six thin walls.
std::vector<ShapeInstance> base_scene() {
  std::vector<ShapeInstance> v;
  v.push_back(shape(Kind::kBox, Cat::kScenery, kWall, {0.1f, 0.6f, 0.6f}, {0, 0.8f, 0}));
  v.push_back(shape(Kind::kSphere, Cat::kTaskObject, kHidden, {0.2f, 0, 0}, {1, 0.8f, 0},
                    Eigen::Quaternionf::Identity(), true));
  v.push_back(shape(Kind::kSphere, Cat::kTaskObject, kBall, {0.3f, 0, 0}, {0, -0.8f, 0},
                    Eigen::Quaternionf::Identity(), true));
  v.push_back(shape(Kind::kBox, Cat::kTaskObject, kCube, {0.25f, 0.25f, 0.25f}, {0, -0.8f, 1.0f},
                    Eigen::Quaternionf(Eigen::AngleAxisf(0.5235988f, Eigen::Vector3f::UnitZ())),
                    true));
  const float h = 0.3f, t = 0.02f;  // crate half size and wall half thickness
  const Eigen::Vector3f c(0, 0.2f, -1.2f);
  for (int axis = 0; axis < 3; ++axis)
    for (int sgn = -1; sgn <= 1; sgn += 2) {
      Eigen::Vector3f size(h, h, h), off(0, 0, 0);
      size[axis] = t, off[axis] = static_cast<float>(sgn) * (h - t);
      v.push_back(shape(Kind::kBox, Cat::kScenery, kCrate, size, c + off));
    }
  v.push_back(shape(Kind::kSphere, Cat::kTaskObject, kInside, {0.1f, 0, 0}, c,
                    Eigen::Quaternionf::Identity(), true));
  v.push_back(shape(Kind::kCapsule, Cat::kTaskObject, kRod, {0.1f, 0, 0.4f}, {0.2f, 1.6f, -1.0f},
                    Eigen::Quaternionf(Eigen::AngleAxisf(1.5707963f, Eigen::Vector3f::UnitX())),
                    true));
  v.push_back(shape(Kind::kCylinder, Cat::kTaskObject, kCan, {0.2f, 0, 0.3f}, {0.1f, -2.0f, -1.0f},
                    Eigen::Quaternionf::Identity(), true));
  return v;
}

class TestScene : public ige::SceneGeometry {
 public:
  explicit TestScene(int envs) : per_env(static_cast<size_t>(envs), base_scene()) {}
  void shapes(int env, std::vector<ShapeInstance>& out) const override {
    out.assign(per_env[static_cast<size_t>(env)].begin(), per_env[static_cast<size_t>(env)].end());
  }
  std::vector<std::string> object_names() const override {
    return {"wall", "hidden", "ball", "cube", "crate", "inside", "rod", "can"};
  }
  ShapeInstance& find(int env, uint16_t obj) {
    for (auto& s : per_env[static_cast<size_t>(env)])
      if (s.object == obj) return s;
    throw std::runtime_error("no such object");
  }
  std::vector<std::vector<ShapeInstance>> per_env;
};

VisionConfig test_config(int w = 96, int h = 72) {
  VisionConfig cfg;
  cfg.camera.position = {-4, 0, 0};
  cfg.camera.target = {0, 0, 0};
  cfg.camera.up = {0, 0, 1};
  cfg.camera.vfov_deg = 60;
  cfg.camera.width = w, cfg.camera.height = h;
  cfg.min_pixels = 3;
  return cfg;
}

// ---- the analytic caster: nearest ray parameter t along (o + t d), or +inf -------------------

constexpr float kInf = std::numeric_limits<float>::infinity();

double hit_sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double r) {
  const double a = d.dot(d), b = 2 * o.dot(d), c = o.dot(o) - r * r, disc = b * b - 4 * a * c;
  if (disc < 0) return kInf;
  const double t0 = (-b - std::sqrt(disc)) / (2 * a), t1 = (-b + std::sqrt(disc)) / (2 * a);
  return t0 > 0 ? t0 : (t1 > 0 ? t1 : kInf);
}
double hit_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& h) {
  double tmin = 0, tmax = kInf;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (std::abs(o[i]) > h[i]) return kInf;
      continue;
    }
    double a = (-h[i] - o[i]) / d[i], b = (h[i] - o[i]) / d[i];
    if (a > b) std::swap(a, b);
    tmin = std::max(tmin, a), tmax = std::min(tmax, b);
  }
  return tmin <= tmax ? tmin : kInf;
}
// Side of the infinite z-axis cylinder of radius r, kept where |z| <= h.
double hit_tube(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double r, double h) {
  const double a = d.x() * d.x() + d.y() * d.y(), b = 2 * (o.x() * d.x() + o.y() * d.y()),
               c = o.x() * o.x() + o.y() * o.y() - r * r, disc = b * b - 4 * a * c;
  if (a < 1e-12 || disc < 0) return kInf;
  for (double t : {(-b - std::sqrt(disc)) / (2 * a), (-b + std::sqrt(disc)) / (2 * a)})
    if (t > 0 && std::abs(o.z() + t * d.z()) <= h) return t;
  return kInf;
}
double hit_local(const ShapeInstance& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  const double r = s.size[0], h = s.size[2];
  switch (s.kind) {
    case Kind::kBox:
      return hit_box(o, d, Eigen::Vector3d(s.size[0], s.size[1], s.size[2]));
    case Kind::kSphere:
      return hit_sphere(o, d, r);
    case Kind::kCapsule:
      return std::min({hit_tube(o, d, r, h), hit_sphere(o - Eigen::Vector3d(0, 0, h), d, r),
                       hit_sphere(o + Eigen::Vector3d(0, 0, h), d, r)});
    case Kind::kCylinder: {
      double t = hit_tube(o, d, r, h);
      for (double zc : {-h, h}) {
        if (std::abs(d.z()) < 1e-12) continue;
        const double tc = (zc - o.z()) / d.z();
        const Eigen::Vector3d p = o + tc * d;
        if (tc > 0 && p.x() * p.x() + p.y() * p.y() <= r * r) t = std::min(t, tc);
      }
      return t;
    }
  }
  return kInf;
}
struct Truth {
  double t = kInf;
  int object = -1;
};
Truth trace(const std::vector<ShapeInstance>& shapes, const Eigen::Vector3d& o,
            const Eigen::Vector3d& d) {
  Truth best;
  for (const auto& s : shapes) {
    const Eigen::Quaterniond q(s.quat[3], s.quat[0], s.quat[1], s.quat[2]);
    const Eigen::Matrix3d rt = q.normalized().toRotationMatrix().transpose();
    const Eigen::Vector3d p(s.pos[0], s.pos[1], s.pos[2]);
    const double t = hit_local(s, rt * (o - p), rt * d);
    if (t < best.t) best.t = t, best.object = s.object;
  }
  return best;
}

std::vector<ige::Pcg32> streams(int envs, uint64_t seed = 7) {
  std::vector<ige::Pcg32> r;
  for (int e = 0; e < envs; ++e) r.push_back(ige::Pcg32::from(seed, static_cast<uint64_t>(e)));
  return r;
}

}  // namespace

TEST_CASE("vision: id and depth images match an analytic ray caster") {
  TestScene scene(1);
  const VisionConfig cfg = test_config();
  VisionSystem vis(scene, 1, cfg);
  auto rng = streams(1);
  vis.update(0, 1, rng);
  const auto ids = vis.id_image(0);
  const auto depth = vis.depth_image(0);
  const Camera& cam = vis.camera(0);
  REQUIRE(ids.size() == 96u * 72u);
  const Eigen::Vector3d o = cam.position.cast<double>();
  int compared = 0, id_mismatch = 0, hits = 0;
  double worst_exact = 0, worst_can = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const Truth t = trace(scene.per_env[0], o, cam.ray_direction(x, y).cast<double>());
      const size_t p = static_cast<size_t>(y * cam.width + x);
      ++compared;
      const int got = ids[p] == VisionSystem::kNoObject ? -1 : ids[p];
      if (got != t.object) {
        ++id_mismatch;
        continue;
      }
      if (t.object < 0) {
        CHECK(std::isinf(depth[p]));
        continue;
      }
      ++hits;
      const double err = std::abs(depth[p] - t.t);
      (t.object == kCan ? worst_can : worst_exact) =
          std::max(t.object == kCan ? worst_can : worst_exact, err);
    }
  // Ids may differ only on silhouette pixels where the 32-gon cylinder and float rounding split
  // from the exact shapes: at most a few out of 6912.
  CHECK(compared == 96 * 72);
  CHECK(hits > 600);
  CHECK(id_mismatch <= 6);
  CHECK(worst_exact < 2e-4);  // boxes, spheres (sphere points), capsules (round curves): exact
  CHECK(worst_can < 2e-3);    // the 32-gon differs from the circle by 0.5 % of r = 1 mm

  // One pixel by hand: the one whose ray passes nearest the ball's centre shows the ball, at the
  // depth of the analytic sphere hit (about 4 - 0.3 m: the camera is 4 m from the ball's centre).
  int bx = -1, by = -1;
  float best = 1e9f;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector3f d = cam.ray_direction(x, y);
      CHECK(d.x() == doctest::Approx(1.0f));  // forward component is 1: depth is along the view
      const Eigen::Vector3f at = cam.position + 4.0f * d;  // where the ray crosses x = 0
      const float miss = std::hypot(at.y() + 0.8f, at.z());
      if (miss < best) best = miss, bx = x, by = y;
    }
  REQUIRE(bx >= 0);
  CHECK(ids[static_cast<size_t>(by * cam.width + bx)] == kBall);
  const double t_ball =
      hit_sphere(o - Eigen::Vector3d(0, -0.8, 0), cam.ray_direction(bx, by).cast<double>(), 0.3);
  CHECK(depth[static_cast<size_t>(by * cam.width + bx)] == doctest::Approx(t_ball).epsilon(1e-5));
  CHECK(t_ball == doctest::Approx(3.7).epsilon(0.01));
}

TEST_CASE("vision: visibility follows occlusion and enclosure, per env") {
  TestScene scene(3);
  // Env 1: the hidden sphere steps out from behind the wall. Env 2: the crate loses its lid
  // facing the camera (moved far away), so the sphere inside shows.
  scene.find(1, kHidden).pos[1] = -0.1f;
  for (auto& s : scene.per_env[2])
    if (s.object == kCrate && s.size[0] < 0.05f && s.pos[0] < -0.2f) s.pos[2] = -50.0f;
  VisionSystem vis(scene, 3, test_config());
  auto rng = streams(3);
  vis.update(0, 3, rng);
  for (int obj : {kBall, kCube, kRod, kCan, kWall, kCrate}) {
    CAPTURE(obj);
    for (int e = 0; e < 3; ++e) CHECK(vis.visible(e, obj));
  }
  CHECK_FALSE(vis.visible(0, kHidden));
  CHECK(vis.pixel_count(0, kHidden) == 0);
  CHECK(vis.visible(1, kHidden));
  CHECK_FALSE(vis.visible(2, kHidden));
  CHECK_FALSE(vis.visible(0, kInside));
  CHECK(vis.pixel_count(0, kInside) == 0);
  CHECK_FALSE(vis.visible(1, kInside));
  CHECK(vis.visible(2, kInside));
  CHECK(vis.ever_seen(1, kHidden));
  CHECK_FALSE(vis.ever_seen(0, kHidden));

  // Counts agree with the id image.
  const auto ids = vis.id_image(1);
  CHECK(static_cast<uint32_t>(std::count(ids.begin(), ids.end(), uint16_t{kBall})) ==
        vis.pixel_count(1, kBall));

  // Move env 0's hidden sphere into the open and update again: only env 0's scene changes.
  scene.find(0, kHidden).pos[1] = -0.1f;
  scene.find(1, kHidden).pos[1] = 0.8f;
  vis.update(0, 2, rng);
  CHECK(vis.visible(0, kHidden));
  CHECK_FALSE(vis.visible(1, kHidden));
  CHECK(vis.ever_seen(1, kHidden));  // it was seen before; last_seen keeps where
  vis.reset_env(1);
  CHECK_FALSE(vis.ever_seen(1, kHidden));

  // The visible surface of the ball lies on its camera-facing half.
  const Eigen::Vector3f c = vis.surface_centroid(0, kBall);
  CHECK(c.x() < 0.0f);
  CHECK(c.x() > -0.3f);
  CHECK(std::abs(c.y() + 0.8f) < 0.05f);
  CHECK(std::isnan(vis.surface_centroid(0, kInside).x()));
}

TEST_CASE("vision: zero noise gives exact anchors, sigma gives the right spread") {
  TestScene scene(1);
  VisionConfig cfg = test_config(8, 6);
  SUBCASE("noise 0") {
    VisionSystem vis(scene, 1, cfg);
    auto rng = streams(1);
    vis.update(0, 1, rng);
    for (uint16_t obj : vis.tracked()) {
      const ShapeInstance& s = scene.find(0, obj);
      const Eigen::Vector3f p = vis.perceived_position(0, obj);
      CHECK(p.x() == s.pos[0]);
      CHECK(p.y() == s.pos[1]);
      CHECK(p.z() == s.pos[2]);
    }
  }
  SUBCASE("an anchor offset turns with its shape") {
    cfg.anchors = {{"cube", Eigen::Vector3f(0.25f, 0, 0)}};  // the cube is turned 30 deg about z
    VisionSystem vis(scene, 1, cfg);
    auto rng = streams(1);
    vis.update(0, 1, rng);
    const Eigen::Vector3f p = vis.perceived_position(0, kCube);
    CHECK(p.x() == doctest::Approx(0.25 * std::cos(0.5235988)));
    CHECK(p.y() == doctest::Approx(-0.8 + 0.25 * std::sin(0.5235988)));
    CHECK(p.z() == doctest::Approx(1.0));
    cfg.anchors = {{"wall", Eigen::Vector3f(0, 0, 1)}};  // not tracked
    CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("'wall'"), ige::UsageError);
  }
  SUBCASE("noise 1.5 cm") {
    cfg.noise_cm = 1.5;
    VisionSystem vis(scene, 1, cfg);
    auto rng = streams(1, 99);
    const int updates = 1500;
    double sum = 0, sum2 = 0;
    long n = 0;
    for (int u = 0; u < updates; ++u) {
      vis.update(0, 1, rng);
      for (uint16_t obj : vis.tracked()) {
        const Eigen::Vector3f err = vis.perceived_position(0, obj) -
                                    Eigen::Map<const Eigen::Vector3f>(scene.find(0, obj).pos);
        for (int a = 0; a < 3; ++a) sum += err[a], sum2 += err[a] * err[a], ++n;
      }
    }
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    CHECK(n == updates * 6 * 3);  // hidden, ball, cube, inside, rod, can
    CHECK(std::abs(mean) < 4 * 0.015 / std::sqrt(static_cast<double>(n)));
    CHECK(sd == doctest::Approx(0.015).epsilon(0.03));
  }
}

TEST_CASE("vision: equal hashes and outputs for 1 and 2 threads") {
  const int envs = 6;
  TestScene scene(envs);
  for (int e = 0; e < envs; ++e) {  // every env a little different
    scene.find(e, kBall).pos[2] = 0.05f * static_cast<float>(e);
    scene.find(e, kHidden).pos[1] = 0.8f - 0.2f * static_cast<float>(e);
  }
  VisionConfig cfg = test_config(40, 30);
  cfg.noise_cm = 2.0;
  auto run = [&](int threads) {
    ige::Executor exec(threads);
    VisionSystem vis(scene, envs, cfg);
    auto rng = streams(envs, 3);
    vis.update_all(exec, rng);
    vis.update_all(exec, rng);
    std::vector<float> perceived;
    for (int e = 0; e < envs; ++e)
      for (uint16_t o : vis.tracked())
        for (int a = 0; a < 3; ++a) perceived.push_back(vis.perceived_position(e, o)[a]);
    CHECK(vis.rays_cast() == 2ull * envs * 40 * 30);
    return std::make_pair(vis.state_hash(), perceived);
  };
  const auto one = run(1), two = run(2);
  CHECK(one.first == two.first);
  CHECK(one.second == two.second);
  // The hash sees the images: a moved ball changes it.
  scene.find(3, kBall).pos[2] += 0.1f;
  CHECK(run(2).first != one.first);
}

TEST_CASE("vision: every packet width gives the same image") {
  TestScene scene(1);
  std::vector<uint16_t> ref_ids;
  std::vector<float> ref_depth;
  for (int packet : {16, 8, 4, 1}) {
    CAPTURE(packet);
    VisionConfig cfg = test_config(30, 22);  // not a multiple of the tiles: partial packets
    cfg.packet = packet;
    VisionSystem vis(scene, 1, cfg);
    auto rng = streams(1);
    vis.update(0, 1, rng);
    std::vector<uint16_t> ids(vis.id_image(0).begin(), vis.id_image(0).end());
    std::vector<float> depth(vis.depth_image(0).begin(), vis.depth_image(0).end());
    CHECK(vis.rays_cast() == 30u * 22u);
    if (ref_ids.empty()) {
      ref_ids = ids, ref_depth = depth;
      continue;
    }
    CHECK(ids == ref_ids);
    for (size_t i = 0; i < depth.size(); ++i)
      if (!std::isinf(depth[i])) CHECK(depth[i] == doctest::Approx(ref_depth[i]).epsilon(1e-5));
  }
}

TEST_CASE("vision: bad configuration is a usage error naming the field") {
  TestScene scene(1);
  VisionConfig cfg = test_config();
  cfg.noise_cm = -0.5;
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg),
                       doctest::Contains("--noise-cm must be between 0 and 2"), ige::UsageError);
  cfg.noise_cm = 2.5;
  CHECK_THROWS_AS(VisionSystem(scene, 1, cfg), ige::UsageError);
  cfg = test_config();
  cfg.tracked = {"ball", "unicorn"};
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("'unicorn'"),
                       ige::UsageError);
  cfg.tracked = {"ball", "ball"};
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("twice"), ige::UsageError);
  cfg = test_config();
  cfg.camera.width = 0;
  CHECK_THROWS_AS(VisionSystem(scene, 1, cfg), ige::UsageError);
  cfg = test_config();
  cfg.packet = 3;
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("packet"), ige::UsageError);
  cfg = test_config();
  cfg.tracked = {"ball"};
  VisionSystem vis(scene, 1, cfg);
  CHECK(vis.tracked().size() == 1);
  CHECK_ASSERT_FIRES(vis.perceived_position(0, kCube));
}

TEST_CASE("vision: per-env cameras, and counts without stored images") {
  TestScene scene(2);
  VisionConfig cfg = test_config(32, 24);
  VisionSystem vis(scene, 2, cfg);
  Camera turned = cfg.camera;
  turned.target = {0, 3, 0};  // env 1 looks away to the left, past the rod
  vis.set_camera(1, turned);
  Camera wrong_size = cfg.camera;
  wrong_size.width = 31;
  CHECK_THROWS_AS(vis.set_camera(1, wrong_size), ige::UsageError);
  auto rng = streams(2);
  vis.update(0, 2, rng);
  CHECK(vis.visible(0, kBall));
  CHECK_FALSE(vis.visible(1, kBall));

  cfg.store_images = false;
  VisionSystem lean(scene, 2, cfg);
  lean.update(0, 2, rng);
  CHECK(lean.id_image(0).empty());
  CHECK(lean.depth_image(0).empty());
  for (int obj = 0; obj < kNumObjects; ++obj)
    CHECK(lean.pixel_count(0, obj) == vis.pixel_count(0, obj));
  CHECK(lean.bytes_per_env() < vis.bytes_per_env());
}

TEST_CASE("vision: tracked_pixels_only gives the tracked objects' counts and centroids exactly") {
  TestScene scene(1);
  // Cameras: the default view, one close by and askew, one among the objects (shapes reaching
  // behind it: the whole image is cast), one looking away from everything.
  std::vector<Camera> cams(4, test_config(64, 48).camera);
  cams[1].position = {-2.5f, -0.5f, 0.8f};
  cams[1].target = {0.2f, -0.3f, -0.2f};
  cams[2].position = {0, -0.8f, 0.5f};  // between the ball and the cube, looking along -y
  cams[2].target = {0, -3, 0.5f};
  cams[3].target = {-8, 0, 0};
  for (int packet : {16, 1}) {
    for (size_t c = 0; c < cams.size(); ++c) {
      CAPTURE(packet);
      CAPTURE(c);
      VisionConfig cfg = test_config(64, 48);
      cfg.camera = cams[c];
      cfg.packet = packet;
      cfg.store_images = false;
      cfg.tracked = {"ball", "cube", "inside", "can"};
      VisionSystem whole(scene, 1, cfg);
      cfg.tracked_pixels_only = true;
      VisionSystem part(scene, 1, cfg);
      auto r1 = streams(1), r2 = streams(1);
      whole.update(0, 1, r1);
      part.update(0, 1, r2);
      CHECK(part.rays_cast() <= whole.rays_cast());
      if (c == 0 || c == 1) CHECK(part.rays_cast() < whole.rays_cast());
      if (c == 2) CHECK(part.rays_cast() == whole.rays_cast());  // a tracked shape behind it
      if (c == 3) CHECK(part.rays_cast() == 0);
      for (uint16_t obj : whole.tracked()) {
        CAPTURE(obj);
        CHECK(part.pixel_count(0, obj) == whole.pixel_count(0, obj));
        CHECK(part.visible(0, obj) == whole.visible(0, obj));
        const Eigen::Vector3f a = part.surface_centroid(0, obj), b = whole.surface_centroid(0, obj);
        for (int k = 0; k < 3; ++k) CHECK(((std::isnan(a[k]) && std::isnan(b[k])) || a[k] == b[k]));
      }
      if (c != 2) CHECK(part.pixel_count(0, kWall) == 0);  // untracked: no partial count
    }
  }
  VisionConfig cfg = test_config();
  cfg.tracked_pixels_only = true;  // with stored images: refused
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("store_images"),
                       ige::UsageError);
}
