// Vision against ground truth: a small synthetic scene whose images an analytic ray caster in
// this file predicts (boxes, spheres, capsules, cylinders with their own maths, not vision's).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "systems/vision/embree_shapes.hpp"
#include "systems/vision/vision.hpp"
#include "tests/common/helpers.hpp"

namespace {

using ige::Camera;
using ige::ShapeInstance;
using ige::vision::VisionConfig;
using ige::vision::VisionSystem;
using Kind = ige::ShapeKind;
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
  cfg.camera.eye[0] = -4, cfg.camera.eye[1] = 0, cfg.camera.eye[2] = 0;
  cfg.camera.fov_y_deg = 60;
  cfg.camera.far_plane = 20;
  cfg.width = w, cfg.height = h;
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

Eigen::Vector3f eye_of(const Camera& c) {
  return {c.eye[0], c.eye[1], c.eye[2]};
}

}  // namespace

TEST_CASE("vision: id and depth images match an analytic ray caster") {
  TestScene scene(1);
  const VisionConfig cfg = test_config();
  VisionSystem vis(scene, 1, cfg);
  vis.update(0, 1);
  const auto ids = vis.id_image(0);
  const auto depth = vis.depth_image(0);
  const Camera& cam = vis.camera(0);
  const int w = cfg.width, h = cfg.height;
  auto ray = [&](int x, int y) { return ige::vision::pixel_ray(cam, w, h, x, y); };
  REQUIRE(ids.size() == 96u * 72u);
  const Eigen::Vector3d o = eye_of(cam).cast<double>();
  int compared = 0, id_mismatch = 0, hits = 0;
  double worst_exact = 0, worst_can = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Truth t = trace(scene.per_env[0], o, ray(x, y).cast<double>());
      const size_t p = static_cast<size_t>(y * w + x);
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
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3f d = ray(x, y);
      CHECK(d.x() == doctest::Approx(1.0f));  // forward component is 1: depth is along the view
      const Eigen::Vector3f at = eye_of(cam) + 4.0f * d;  // where the ray crosses x = 0
      const float miss = std::hypot(at.y() + 0.8f, at.z());
      if (miss < best) best = miss, bx = x, by = y;
    }
  REQUIRE(bx >= 0);
  CHECK(ids[static_cast<size_t>(by * w + bx)] == kBall);
  const double t_ball =
      hit_sphere(o - Eigen::Vector3d(0, -0.8, 0), ray(bx, by).cast<double>(), 0.3);
  CHECK(depth[static_cast<size_t>(by * w + bx)] == doctest::Approx(t_ball).epsilon(1e-5));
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
  vis.update(0, 3);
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

  // Counts agree with the id image.
  const auto ids = vis.id_image(1);
  CHECK(static_cast<uint32_t>(std::count(ids.begin(), ids.end(), uint16_t{kBall})) ==
        vis.pixel_count(1, kBall));

  // Move env 0's hidden sphere into the open and update again: only env 0's scene changes.
  scene.find(0, kHidden).pos[1] = -0.1f;
  scene.find(1, kHidden).pos[1] = 0.8f;
  vis.update(0, 2);
  CHECK(vis.visible(0, kHidden));
  CHECK_FALSE(vis.visible(1, kHidden));
}

TEST_CASE("vision: equal hashes and outputs for 1 and 2 threads") {
  const int envs = 6;
  TestScene scene(envs);
  for (int e = 0; e < envs; ++e) {  // every env a little different
    scene.find(e, kBall).pos[2] = 0.05f * static_cast<float>(e);
    scene.find(e, kHidden).pos[1] = 0.8f - 0.2f * static_cast<float>(e);
  }
  const VisionConfig cfg = test_config(40, 30);
  auto run = [&](int threads) {
    ige::Executor exec(threads);
    VisionSystem vis(scene, envs, cfg);
    vis.update_all(exec);
    vis.update_all(exec);
    std::vector<uint32_t> counts;
    for (int e = 0; e < envs; ++e)
      for (int o = 0; o < kNumObjects; ++o) counts.push_back(vis.pixel_count(e, o));
    CHECK(vis.rays_cast() == 2ull * envs * 40 * 30);
    return std::make_pair(vis.state_hash(), counts);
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
    vis.update(0, 1);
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
  cfg.tracked = {"ball", "unicorn"};
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("'unicorn'"),
                       ige::UsageError);
  cfg.tracked = {"ball", "ball"};
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("twice"), ige::UsageError);
  cfg = test_config();
  cfg.width = 0;
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("width"), ige::UsageError);
  cfg = test_config();
  cfg.camera.projection = Camera::Projection::kOrthographic;
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("perspective"),
                       ige::UsageError);
  cfg = test_config();
  cfg.camera.far_plane = cfg.camera.near_plane;
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("far_plane"),
                       ige::UsageError);
  cfg = test_config();
  cfg.packet = 3;
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("packet"), ige::UsageError);
  cfg = test_config();
  cfg.tracked = {"ball"};
  VisionSystem vis(scene, 1, cfg);
  CHECK(vis.tracked().size() == 1);
  CHECK_ASSERT_FIRES(vis.pixel_count(0, kNumObjects));
}

TEST_CASE("vision: per-env cameras, and counts without stored images") {
  TestScene scene(2);
  VisionConfig cfg = test_config(32, 24);
  VisionSystem vis(scene, 2, cfg);
  Camera turned = cfg.camera;
  turned.target[1] = 3;  // env 1 looks away to the left, past the rod
  vis.set_camera(1, turned);
  Camera along_up = cfg.camera;
  along_up.up[0] = 1, along_up.up[2] = 0;
  CHECK_THROWS_WITH_AS(vis.set_camera(1, along_up), doctest::Contains("parallel"), ige::UsageError);
  vis.update(0, 2);
  CHECK(vis.visible(0, kBall));
  CHECK_FALSE(vis.visible(1, kBall));

  cfg.store_images = false;
  VisionSystem lean(scene, 2, cfg);
  lean.update(0, 2);
  CHECK(lean.id_image(0).empty());
  CHECK(lean.depth_image(0).empty());
  for (int obj = 0; obj < kNumObjects; ++obj)
    CHECK(lean.pixel_count(0, obj) == vis.pixel_count(0, obj));
  CHECK(lean.bytes_per_env() < vis.bytes_per_env());
}

TEST_CASE("vision: tracked_pixels_only gives the tracked objects' counts exactly") {
  TestScene scene(1);
  // Cameras: the default view, one close by and askew, one among the objects (shapes reaching
  // behind it: the whole image is cast), one looking away from everything.
  std::vector<Camera> cams(4, test_config(64, 48).camera);
  auto place = [](Camera& c, Eigen::Vector3f eye, Eigen::Vector3f target) {
    for (int k = 0; k < 3; ++k) c.eye[k] = eye[k], c.target[k] = target[k];
  };
  place(cams[1], {-2.5f, -0.5f, 0.8f}, {0.2f, -0.3f, -0.2f});
  place(cams[2], {0, -0.8f, 0.5f}, {0, -3, 0.5f});  // between the ball and the cube, along -y
  place(cams[3], {-4, 0, 0}, {-8, 0, 0});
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
      whole.update(0, 1);
      part.update(0, 1);
      CHECK(part.rays_cast() <= whole.rays_cast());
      if (c == 0 || c == 1) CHECK(part.rays_cast() < whole.rays_cast());
      if (c == 2) CHECK(part.rays_cast() == whole.rays_cast());  // a tracked shape behind it
      if (c == 3) CHECK(part.rays_cast() == 0);
      for (uint16_t obj : whole.tracked()) {
        CAPTURE(obj);
        CHECK(part.pixel_count(0, obj) == whole.pixel_count(0, obj));
        CHECK(part.visible(0, obj) == whole.visible(0, obj));
      }
      if (c != 2) CHECK(part.pixel_count(0, kWall) == 0);  // untracked: no partial count
    }
  }
  VisionConfig cfg = test_config();
  cfg.tracked_pixels_only = true;  // with stored images: refused
  CHECK_THROWS_WITH_AS(VisionSystem(scene, 1, cfg), doctest::Contains("store_images"),
                       ige::UsageError);
}

namespace {

// Vision's box and cylinder triangles as they were before the mesh builder was shared
// (systems/vision/vision.cpp, append_shape_mesh): 8 shared corners, a 32-gon from double cosines.
void old_vision_mesh(ige::ShapeKind kind, const float size[3], std::vector<float>& verts,
                     std::vector<uint32_t>& tris) {
  auto v = [&](float x, float y, float z) { verts.insert(verts.end(), {x, y, z}); };
  auto t = [&](uint32_t a, uint32_t b, uint32_t c) { tris.insert(tris.end(), {a, b, c}); };
  if (kind == Kind::kBox) {
    const float hx = size[0], hy = size[1], hz = size[2];
    for (int i = 0; i < 8; ++i) v(i & 1 ? hx : -hx, i & 2 ? hy : -hy, i & 4 ? hz : -hz);
    const uint32_t f[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                              {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : f) t(q[0], q[1], q[2]), t(q[0], q[2], q[3]);
    return;
  }
  const float r = size[0], h = size[2];
  const int n = 32;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * 3.14159265358979323846 * i / n;
    v(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), -h);
    v(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), h);
  }
  v(0, 0, -h), v(0, 0, h);
  for (uint32_t i = 0; i < 32; ++i) {
    const uint32_t j = (i + 1) % 32;
    t(2 * i, 2 * j, 2 * j + 1), t(2 * i, 2 * j + 1, 2 * i + 1);
    t(64, 2 * j, 2 * i);
    t(65, 2 * i + 1, 2 * j + 1);
  }
}

double mesh_volume(const std::vector<float>& v, const std::vector<uint32_t>& t) {
  double vol = 0;
  for (size_t k = 0; k < t.size(); k += 3) {
    const Eigen::Vector3d a(v[3 * t[k]], v[3 * t[k] + 1], v[3 * t[k] + 2]),
        b(v[3 * t[k + 1]], v[3 * t[k + 1] + 1], v[3 * t[k + 1] + 2]),
        c(v[3 * t[k + 2]], v[3 * t[k + 2] + 1], v[3 * t[k + 2] + 2]);
    vol += a.dot(b.cross(c)) / 6.0;
  }
  return vol;
}

}  // namespace

TEST_CASE("vision's triangles from the shared mesh builder: the surfaces it cast at before") {
  // The same corners (to a float rounding of the cylinder's cosines), the same number of
  // triangles, wound outwards, enclosing the same volume: only how a face is split in two and
  // how often a corner is listed changed.
  const float box[3] = {0.3f, 0.05f, 0.2f}, cyl[3] = {0.02f, 0, 0.06f};
  for (const auto& [kind, size] : {std::pair{Kind::kBox, box}, std::pair{Kind::kCylinder, cyl}}) {
    CAPTURE(static_cast<int>(kind));
    std::vector<float> nv, ov;
    std::vector<uint32_t> nt, ot;
    nv.assign(6, 0.0f);  // vertices already there: the new indices must be offset past them
    REQUIRE(ige::vision::append_shape_triangles(kind, size, nv, nt));
    CHECK(*std::min_element(nt.begin(), nt.end()) == 2u);
    nv.erase(nv.begin(), nv.begin() + 6);
    for (uint32_t& i : nt) i -= 2;
    old_vision_mesh(kind, size, ov, ot);
    CHECK(nt.size() == ot.size());
    const double scale = std::max({size[0], size[1], size[2]});
    CHECK(mesh_volume(nv, nt) == doctest::Approx(mesh_volume(ov, ot)).epsilon(1e-5));
    CHECK(mesh_volume(nv, nt) > 0);
    // Each corner of either mesh is a corner of the other.
    auto nearest = [](const std::vector<float>& from, const std::vector<float>& to, size_t i) {
      double best = 1e30;
      for (size_t j = 0; j < to.size(); j += 3)
        best = std::min(best, std::hypot(double{from[i] - to[j]}, double{from[i + 1] - to[j + 1]},
                                         double{from[i + 2] - to[j + 2]}));
      return best;
    };
    for (size_t i = 0; i < nv.size(); i += 3) CHECK(nearest(nv, ov, i) < 1e-6 * scale);
    for (size_t i = 0; i < ov.size(); i += 3) CHECK(nearest(ov, nv, i) < 1e-6 * scale);
  }
  std::vector<float> v;
  std::vector<uint32_t> t;
  const float ball[3] = {0.1f, 0, 0};
  CHECK_FALSE(ige::vision::append_shape_triangles(Kind::kSphere, ball, v, t));
  CHECK(v.empty());
}
