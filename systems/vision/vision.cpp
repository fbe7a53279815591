#include "systems/vision/vision.hpp"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <sstream>
#include <tuple>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "systems/vision/shape_mesh.hpp"

namespace ige::vision {

// ---------------------------------------------------------------------------------------------
// Meshes and transforms

bool append_shape_mesh(ShapeInstance::Kind kind, const float size[3], std::vector<float>& verts,
                       std::vector<uint32_t>& tris) {
  const auto base = static_cast<uint32_t>(verts.size() / 3);
  auto v = [&](float x, float y, float z) { verts.insert(verts.end(), {x, y, z}); };
  auto t = [&](uint32_t a, uint32_t b, uint32_t c) {
    tris.insert(tris.end(), {base + a, base + b, base + c});
  };
  if (kind == ShapeInstance::Kind::kBox) {
    const float hx = size[0], hy = size[1], hz = size[2];
    for (int i = 0; i < 8; ++i) v(i & 1 ? hx : -hx, i & 2 ? hy : -hy, i & 4 ? hz : -hz);
    // Two triangles per face, wound outwards (Embree does not cull, but render may reuse them).
    const uint32_t f[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                              {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : f) t(q[0], q[1], q[2]), t(q[0], q[2], q[3]);
    return true;
  }
  if (kind == ShapeInstance::Kind::kCylinder) {
    const float r = size[0], h = size[2];
    const int n = kCylinderSegments;
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * 3.14159265358979323846 * i / n;
      const auto c = static_cast<float>(r * std::cos(a)), s = static_cast<float>(r * std::sin(a));
      v(c, s, -h), v(c, s, h);
    }
    v(0, 0, -h), v(0, 0, h);
    const auto un = static_cast<uint32_t>(n);
    for (uint32_t i = 0; i < un; ++i) {
      const uint32_t j = (i + 1) % un;
      t(2 * i, 2 * j, 2 * j + 1), t(2 * i, 2 * j + 1, 2 * i + 1);  // side
      t(2 * un, 2 * j, 2 * i);                                     // bottom cap
      t(2 * un + 1, 2 * i + 1, 2 * j + 1);                         // top cap
    }
    return true;
  }
  return false;
}

void shape_transform(const float pos[3], const float quat[4], float out[12]) {
  const float x = quat[0], y = quat[1], z = quat[2], w = quat[3];
  // Column-major: out[c * 3 + r] = R(r, c); columns 0-2 rotation, column 3 translation.
  out[0] = 1 - 2 * (y * y + z * z), out[1] = 2 * (x * y + w * z), out[2] = 2 * (x * z - w * y);
  out[3] = 2 * (x * y - w * z), out[4] = 1 - 2 * (x * x + z * z), out[5] = 2 * (y * z + w * x);
  out[6] = 2 * (x * z + w * y), out[7] = 2 * (y * z - w * x), out[8] = 1 - 2 * (x * x + y * y);
  out[9] = pos[0], out[10] = pos[1], out[11] = pos[2];
}

// ---------------------------------------------------------------------------------------------
// Camera and config

void Camera::basis(Eigen::Vector3f& forward, Eigen::Vector3f& right,
                   Eigen::Vector3f& true_up) const {
  forward = (target - position).normalized();
  right = forward.cross(up).normalized();
  true_up = right.cross(forward);
}

Eigen::Vector3f Camera::ray_direction(int x, int y) const {
  Eigen::Vector3f f, r, u;
  basis(f, r, u);
  const float th = std::tan(0.5f * vfov_deg * 3.14159265f / 180.0f);
  const float aspect = static_cast<float>(width) / static_cast<float>(height);
  const float px =
      (2.0f * (static_cast<float>(x) + 0.5f) / static_cast<float>(width) - 1.0f) * th * aspect;
  const float py = (1.0f - 2.0f * (static_cast<float>(y) + 0.5f) / static_cast<float>(height)) * th;
  return f + px * r + py * u;
}

namespace {

void check_camera(const Camera& c, const char* what) {
  auto fail = [&](const std::string& m) { throw UsageError(std::string(what) + ": " + m); };
  if (c.width < 1 || c.height < 1 || c.width > 4096 || c.height > 4096)
    fail("width and height must be 1 to 4096 pixels");
  if (!(c.vfov_deg > 0.0f && c.vfov_deg < 180.0f)) fail("vfov_deg must be in (0, 180) degrees");
  const Eigen::Vector3f d = c.target - c.position;
  if (!(d.norm() > 1e-6f)) fail("target must differ from position");
  if (!(d.normalized().cross(c.up).norm() > 1e-4f)) fail("up must not be parallel to the view");
}

}  // namespace

void validate(const VisionConfig& cfg) {
  if (!(cfg.noise_cm >= 0.0 && cfg.noise_cm <= 2.0)) {
    std::ostringstream m;
    m << "--noise-cm must be between 0 and 2 (centimetres), got " << cfg.noise_cm;
    throw UsageError(m.str());
  }
  if (cfg.min_pixels < 1) throw UsageError("vision min_pixels must be >= 1");
  if (!(cfg.far > 0.0f)) throw UsageError("vision far must be > 0 metres");
  if (cfg.packet != 1 && cfg.packet != 4 && cfg.packet != 8 && cfg.packet != 16)
    throw UsageError("vision packet must be 1, 4, 8 or 16");
  check_camera(cfg.camera, "vision camera");
  if (cfg.tracked_pixels_only && cfg.store_images)
    throw UsageError(
        "vision tracked_pixels_only needs store_images off (the images would be "
        "partial)");
}

// ---------------------------------------------------------------------------------------------
// Embree state

namespace {

using ProtoKey = std::tuple<uint8_t, float, float, float>;

ProtoKey key_of(const ShapeInstance& s) {
  // Only the size fields the kind reads, so unused fields cannot split prototypes.
  switch (s.kind) {
    case ShapeInstance::Kind::kBox:
      return {0, s.size[0], s.size[1], s.size[2]};
    case ShapeInstance::Kind::kSphere:
      return {1, s.size[0], 0, 0};
    case ShapeInstance::Kind::kCapsule:
      return {2, s.size[0], 0, s.size[2]};
    case ShapeInstance::Kind::kCylinder:
      return {3, s.size[0], 0, s.size[2]};
  }
  return {};
}

bool same_pose(const float* cached, const ShapeInstance& s) {
  return std::memcmp(cached, s.pos, 3 * sizeof(float)) == 0 &&
         std::memcmp(cached + 3, s.quat, 4 * sizeof(float)) == 0;
}

// One scratch shape list per thread: update() runs inside a range task and must not allocate
// once the list has grown to the scene's shape count.
std::vector<ShapeInstance>& scratch_shapes() {
  thread_local std::vector<ShapeInstance> v;
  return v;
}
std::vector<double>& scratch_sums() {
  thread_local std::vector<double> v;
  return v;
}

// The packet types Embree offers, behind one interface so the tile loop is written once.
template <int N>
struct Packet;
template <>
struct Packet<16> {
  using RayHit = RTCRayHit16;
  static constexpr int kW = 4, kH = 4;
  static void intersect(const int* valid, RTCScene s, RTCIntersectContext* c, RayHit* r) {
    rtcIntersect16(valid, s, c, r);
  }
};
template <>
struct Packet<8> {
  using RayHit = RTCRayHit8;
  static constexpr int kW = 4, kH = 2;
  static void intersect(const int* valid, RTCScene s, RTCIntersectContext* c, RayHit* r) {
    rtcIntersect8(valid, s, c, r);
  }
};
template <>
struct Packet<4> {
  using RayHit = RTCRayHit4;
  static constexpr int kW = 2, kH = 2;
  static void intersect(const int* valid, RTCScene s, RTCIntersectContext* c, RayHit* r) {
    rtcIntersect4(valid, s, c, r);
  }
};

}  // namespace

struct VisionSystem::Impl {
  RTCDevice device = nullptr;
  std::atomic<int64_t> embree_bytes{0};
  int64_t proto_bytes = 0;
  std::mutex error_mutex;  // Embree may report from any thread
  std::string error;

  std::mutex proto_mutex;  // guards protos for the rare prototype made after construction
  std::map<ProtoKey, RTCScene> protos;

  int num_shapes = 0;
  std::vector<RTCScene> scenes;        // per env
  std::vector<RTCGeometry> instances;  // [env * num_shapes + shape]
  std::vector<ProtoKey> instance_key;  // prototype each instance points at
  std::vector<float> poses;            // [env][shape][7]: the pose last given to Embree
  std::vector<uint8_t> committed;      // per env: its scene has been committed once

  static void on_error(void* self, RTCError code, const char* str) {
    auto* impl = static_cast<Impl*>(self);
    std::lock_guard<std::mutex> lock(impl->error_mutex);
    if (impl->error.empty())
      impl->error =
          "Embree error " + std::to_string(static_cast<int>(code)) + ": " + (str ? str : "");
  }
  static bool on_memory(void* self, ssize_t bytes, bool /*post*/) {
    static_cast<Impl*>(self)->embree_bytes.fetch_add(static_cast<int64_t>(bytes),
                                                     std::memory_order_relaxed);
    return true;
  }

  RTCScene make_proto(const ShapeInstance& s) {
    RTCScene scene = rtcNewScene(device);
    // Prototypes never change: let Embree spend build time on the best tree.
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry g = nullptr;
    if (s.kind == ShapeInstance::Kind::kSphere) {
      // Embree's sphere point is an exact ray-sphere test.
      g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
      auto* v = static_cast<float*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16, 1));
      v[0] = v[1] = v[2] = 0.0f, v[3] = s.size[0];
    } else if (s.kind == ShapeInstance::Kind::kCapsule) {
      // A round linear curve of constant radius is a cylinder capped by two spheres: a capsule,
      // exactly. One segment, no neighbours, so both end spheres are drawn.
      g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE);
      auto* v = static_cast<float*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16, 2));
      const float r = s.size[0], h = s.size[2];
      v[0] = 0, v[1] = 0, v[2] = -h, v[3] = r, v[4] = 0, v[5] = 0, v[6] = h, v[7] = r;
      auto* idx = static_cast<unsigned*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT, 4, 1));
      idx[0] = 0;
      auto* flags = static_cast<unsigned char*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_FLAGS, 0, RTC_FORMAT_UCHAR, 1, 1));
      flags[0] = 0;
    } else {
      std::vector<float> verts;
      std::vector<uint32_t> tris;
      append_shape_mesh(s.kind, s.size, verts, tris);
      g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
      auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
          g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, verts.size() / 3));
      std::copy(verts.begin(), verts.end(), v);
      auto* t = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
          g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, tris.size() / 3));
      std::copy(tris.begin(), tris.end(), t);
    }
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
    return scene;
  }

  RTCScene proto_for(const ShapeInstance& s) {
    std::lock_guard<std::mutex> lock(proto_mutex);
    auto [it, fresh] = protos.try_emplace(key_of(s), nullptr);
    if (fresh) it->second = make_proto(s);
    return it->second;
  }

  ~Impl() {
    for (RTCGeometry g : instances)
      if (g) rtcReleaseGeometry(g);
    for (RTCScene s : scenes)
      if (s) rtcReleaseScene(s);
    for (auto& [k, s] : protos) rtcReleaseScene(s);
    if (device) rtcReleaseDevice(device);
  }
};

// ---------------------------------------------------------------------------------------------
// VisionSystem

VisionSystem::VisionSystem(const SceneGeometry& geometry, int num_envs, VisionConfig cfg)
    : geometry_(geometry), num_envs_(num_envs), cfg_(std::move(cfg)), impl_(new Impl) {
  validate(cfg_);
  if (num_envs_ < 1) throw UsageError("vision needs at least one env");
  names_ = geometry_.object_names();
  if (names_.size() >= kNoObject) throw UsageError("vision: too many object ids (max 65534)");

  std::vector<ShapeInstance> shapes;
  geometry_.shapes(0, shapes);
  if (cfg_.tracked.empty()) {
    for (const auto& s : shapes)
      if (s.category == ShapeInstance::Category::kTaskObject &&
          std::find(tracked_.begin(), tracked_.end(), s.object) == tracked_.end())
        tracked_.push_back(s.object);
    std::sort(tracked_.begin(), tracked_.end());
    for (uint16_t o : tracked_) cfg_.tracked.push_back(names_.at(o));
  } else {
    for (const auto& n : cfg_.tracked) {
      const int id = object_id(n);
      if (id < 0) {
        std::string all;
        for (const auto& x : names_) all += (all.empty() ? "" : ", ") + x;
        throw UsageError("vision tracked object '" + n + "' is not in the scene (objects: " + all +
                         ")");
      }
      if (std::find(tracked_.begin(), tracked_.end(), id) != tracked_.end())
        throw UsageError("vision tracked object '" + n + "' is listed twice");
      tracked_.push_back(static_cast<uint16_t>(id));
    }
  }
  slot_of_object_.assign(names_.size(), -1);
  for (size_t i = 0; i < tracked_.size(); ++i)
    slot_of_object_[tracked_[i]] = static_cast<int16_t>(i);
  anchor_offset_.assign(tracked_.size() * 3, 0.0f);
  for (const auto& a : cfg_.anchors) {
    const int id = object_id(a.object);
    if (id < 0 || slot_of_object_[static_cast<size_t>(id)] < 0)
      throw UsageError("vision anchor object '" + a.object + "' is not a tracked object");
    for (int k = 0; k < 3; ++k)
      anchor_offset_[3 * static_cast<size_t>(slot_of_object_[static_cast<size_t>(id)]) +
                     static_cast<size_t>(k)] = a.offset[k];
  }

  cameras_.assign(static_cast<size_t>(num_envs_), cfg_.camera);
  pixels_ = static_cast<size_t>(cfg_.camera.width) * static_cast<size_t>(cfg_.camera.height);
  const auto ne = static_cast<size_t>(num_envs_);
  const size_t nt = tracked_.size();
  counts_.assign(ne * names_.size(), 0);
  perceived_.assign(ne * nt * 3, 0.0f);
  last_seen_.assign(ne * nt * 3, 0.0f);
  centroid_.assign(ne * nt * 3, std::numeric_limits<float>::quiet_NaN());
  seen_.assign(ne * nt, 0);
  rays_.assign(ne, 0);
  if (cfg_.store_images) {
    ids_.assign(ne * pixels_, kNoObject);
    depth_.assign(ne * pixels_, std::numeric_limits<float>::infinity());
  }

  Impl& m = *impl_;
#if defined(__SANITIZE_THREAD__)
  // Under ThreadSanitizer Embree builds on the calling thread: its TBB workers (libtbb and
  // libembree3 are not built with TSan) take a new device's builds through hand-offs TSan cannot
  // see, so a worker started for an earlier device read the next device's config strings as a
  // race (22 December, test_scenes). The trees and rays are the same; only the build is serial.
  m.device = rtcNewDevice("verbose=0,threads=1");
#else
  m.device = rtcNewDevice("verbose=0");
#endif
  if (!m.device)
    throw RuntimeFailure("vision: Embree device failed to start (error " +
                         std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(m.device, &Impl::on_error, &m);
  rtcSetDeviceMemoryMonitorFunction(m.device, &Impl::on_memory, &m);

  // Prototypes first (from every env, so no prototype is built during a step), then the
  // per-env scenes; the memory between the two marks is what the envs cost.
  m.num_shapes = static_cast<int>(shapes.size());
  for (int e = 0; e < num_envs_; ++e) {
    if (e > 0) geometry_.shapes(e, shapes);
    if (static_cast<int>(shapes.size()) != m.num_shapes)
      throw UsageError("vision: env " + std::to_string(e) + " lists " +
                       std::to_string(shapes.size()) + " shapes, env 0 lists " +
                       std::to_string(m.num_shapes) + "; every env must list the same shapes");
    for (const auto& s : shapes) {
      if (s.object >= names_.size())
        throw UsageError("vision: env " + std::to_string(e) + " has a shape of object " +
                         std::to_string(s.object) + " but the scene names only " +
                         std::to_string(names_.size()) + " objects");
      m.proto_for(s);
    }
  }
  m.proto_bytes = m.embree_bytes.load();
  const auto ns = static_cast<size_t>(m.num_shapes);
  m.scenes.assign(ne, nullptr);
  m.instances.assign(ne * ns, nullptr);
  m.instance_key.assign(ne * ns, ProtoKey{});
  m.poses.assign(ne * ns * 7, std::numeric_limits<float>::quiet_NaN());
  m.committed.assign(ne, 0);
  for (int e = 0; e < num_envs_; ++e) {
    geometry_.shapes(e, shapes);
    RTCScene scene = rtcNewScene(m.device);
    // The top level holds one instance per shape and is rebuilt whenever something moved, so a
    // fast build matters more than the last bit of tree quality (measured: bench README).
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_LOW);
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_DYNAMIC);
    for (size_t i = 0; i < ns; ++i) {
      RTCGeometry inst = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(inst, m.proto_for(shapes[i]));
      rtcAttachGeometryByID(scene, inst, static_cast<unsigned>(i));
      m.instances[static_cast<size_t>(e) * ns + i] = inst;
      m.instance_key[static_cast<size_t>(e) * ns + i] = key_of(shapes[i]);
    }
    m.scenes[static_cast<size_t>(e)] = scene;
  }
  if (!m.error.empty()) throw RuntimeFailure("vision: " + m.error);
  // Room for the shape lists of this thread; other threads grow theirs on their first update.
  scratch_shapes().reserve(ns);
}

VisionSystem::~VisionSystem() = default;

int VisionSystem::object_id(const std::string& name) const {
  auto it = std::find(names_.begin(), names_.end(), name);
  return it == names_.end() ? -1 : static_cast<int>(it - names_.begin());
}

void VisionSystem::set_camera(int env, const Camera& cam) {
  check_camera(cam, "vision set_camera");
  IGE_ASSERT(env >= 0 && env < num_envs_, "env out of range");
  if (cam.width != cfg_.camera.width || cam.height != cfg_.camera.height)
    throw UsageError("vision set_camera: the image size must stay " +
                     std::to_string(cfg_.camera.width) + "x" + std::to_string(cfg_.camera.height));
  cameras_[static_cast<size_t>(env)] = cam;
}

void VisionSystem::reset_env(int env) {
  IGE_ASSERT(env >= 0 && env < num_envs_, "env out of range");
  const size_t nt = tracked_.size();
  std::fill_n(seen_.begin() + static_cast<std::ptrdiff_t>(static_cast<size_t>(env) * nt), nt, 0);
}

size_t VisionSystem::tracked_slot(int object) const {
  IGE_ASSERT(object >= 0 && static_cast<size_t>(object) < slot_of_object_.size() &&
                 slot_of_object_[static_cast<size_t>(object)] >= 0,
             "vision: the object is not tracked (see VisionConfig::tracked)");
  return static_cast<size_t>(slot_of_object_[static_cast<size_t>(object)]);
}

uint32_t VisionSystem::pixel_count(int env, int object) const {
  IGE_ASSERT(
      env >= 0 && env < num_envs_ && object >= 0 && static_cast<size_t>(object) < names_.size(),
      "env or object out of range");
  return counts_[static_cast<size_t>(env) * names_.size() + static_cast<size_t>(object)];
}

namespace {
Eigen::Vector3f vec_at(const std::vector<float>& v, size_t i) {
  return {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
}
}  // namespace

Eigen::Vector3f VisionSystem::perceived_position(int env, int object) const {
  return vec_at(perceived_, static_cast<size_t>(env) * tracked_.size() + tracked_slot(object));
}
Eigen::Vector3f VisionSystem::last_seen_position(int env, int object) const {
  return vec_at(last_seen_, static_cast<size_t>(env) * tracked_.size() + tracked_slot(object));
}
bool VisionSystem::ever_seen(int env, int object) const {
  return seen_[static_cast<size_t>(env) * tracked_.size() + tracked_slot(object)] != 0;
}
Eigen::Vector3f VisionSystem::surface_centroid(int env, int object) const {
  return vec_at(centroid_, static_cast<size_t>(env) * tracked_.size() + tracked_slot(object));
}

std::span<const uint16_t> VisionSystem::id_image(int env) const {
  if (!cfg_.store_images) return {};
  return std::span<const uint16_t>(ids_).subspan(static_cast<size_t>(env) * pixels_, pixels_);
}
std::span<const float> VisionSystem::depth_image(int env) const {
  if (!cfg_.store_images) return {};
  return std::span<const float>(depth_).subspan(static_cast<size_t>(env) * pixels_, pixels_);
}

uint64_t VisionSystem::rays_cast() const {
  uint64_t n = 0;
  for (uint64_t r : rays_) n += r;
  return n;
}

uint64_t VisionSystem::state_hash() const {
  StateHasher h;
  const size_t nt = tracked_.size(), no = names_.size();
  for (size_t e = 0; e < static_cast<size_t>(num_envs_); ++e) {
    h.add_bytes(&counts_[e * no], no * sizeof(uint32_t));
    h.add_bytes(&perceived_[e * nt * 3], nt * 3 * sizeof(float));
    h.add_bytes(&seen_[e * nt], nt);
    if (cfg_.store_images) {
      h.add_bytes(&ids_[e * pixels_], pixels_ * sizeof(uint16_t));
      h.add_bytes(&depth_[e * pixels_], pixels_ * sizeof(float));
    }
  }
  return h.digest();
}

double VisionSystem::bytes_per_env() const {
  const auto ne = static_cast<double>(num_envs_);
  double own = 0;
  own += static_cast<double>(counts_.size() * sizeof(uint32_t));
  own += static_cast<double>((perceived_.size() + last_seen_.size() + centroid_.size()) *
                             sizeof(float));
  own += static_cast<double>(seen_.size() + rays_.size() * sizeof(uint64_t));
  own += static_cast<double>(ids_.size() * sizeof(uint16_t) + depth_.size() * sizeof(float));
  own += static_cast<double>(cameras_.size() * sizeof(Camera));
  own += static_cast<double>(impl_->poses.size() * sizeof(float) +
                             impl_->instances.size() * (sizeof(RTCGeometry) + sizeof(ProtoKey)));
  const double embree = static_cast<double>(impl_->embree_bytes.load());
  return own / ne + embree / ne;
}

void VisionSystem::update_all(Executor& exec, std::span<Pcg32> rngs) {
  // One env is thousands of rays, so even a single env is a task worth its overhead.
  exec.parallel_for(num_envs_, 1, [&](int b, int e) { update(b, e, rngs); });
}

namespace {

// What one env's pass needs, gathered once so the tile loop reads plain locals.
struct Frame {
  RTCScene scene;
  const ShapeInstance* shapes;
  int width, height;
  float far;
  Eigen::Vector3f org, fwd, right, up;
  float sx, sy;  // image-plane half extents: tan(fov / 2) * aspect, tan(fov / 2)
  uint16_t* ids;
  float* depth;
  uint32_t* counts;
  const int16_t* slot;
  double* sums;  // [tracked][3]: hit-point sums of tracked objects
  // Pixel rectangles {x0, y0, x1, y1} (inclusive) to cast; null: the whole image.
  const int* rects = nullptr;
  int num_rects = 0;
};

// Whether the w x h block of pixels at (x, y) meets one of the frame's rectangles.
inline bool block_wanted(const Frame& f, int x, int y, int w, int h) {
  if (!f.rects) return true;
  for (int r = 0; r < f.num_rects; ++r) {
    const int* q = f.rects + 4 * r;
    if (x <= q[2] && x + w - 1 >= q[0] && y <= q[3] && y + h - 1 >= q[1]) return true;
  }
  return false;
}

// The radius of a sphere about the shape's centre that holds it.
float bounding_radius(const ShapeInstance& s) {
  switch (s.kind) {
    case ShapeInstance::Kind::kBox:
      return std::sqrt(s.size[0] * s.size[0] + s.size[1] * s.size[1] + s.size[2] * s.size[2]);
    case ShapeInstance::Kind::kSphere:
      return s.size[0];
    case ShapeInstance::Kind::kCapsule:
      return s.size[0] + s.size[2];
    case ShapeInstance::Kind::kCylinder:
      return std::sqrt(s.size[0] * s.size[0] + s.size[2] * s.size[2]);
  }
  return 0.0f;
}

// The pixels whose centre rays can meet the sphere (c, r): the rectangle about the image of the
// box around it, one pixel wider on every side for rounding (empty when the box is wholly behind
// the camera, whose rays all go forward). False when the box straddles the camera's plane (then
// any pixel may).
bool sphere_rect(const Frame& f, const float c[3], float r, int out[4]) {
  float u0 = std::numeric_limits<float>::infinity(), u1 = -u0, v0 = u0, v1 = -u0;
  int behind = 0;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3f p(c[0] + ((k & 1) ? r : -r), c[1] + ((k & 2) ? r : -r),
                            c[2] + ((k & 4) ? r : -r));
    const Eigen::Vector3f d = p - f.org;
    const float z = d.dot(f.fwd);
    if (!(z > 1e-3f)) {
      ++behind;
      continue;
    }
    const float u = d.dot(f.right) / z, v = d.dot(f.up) / z;
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  }
  if (behind == 8) {
    out[0] = out[1] = 1, out[2] = out[3] = 0;  // nothing of it in front
    return true;
  }
  if (behind > 0) return false;
  // Inverse of pixel_dir: u = (2 (px + 0.5) / W - 1) sx, v = (1 - 2 (py + 0.5) / H) sy.
  const float W = static_cast<float>(f.width), H = static_cast<float>(f.height);
  const float px0 = (u0 / f.sx + 1.0f) * 0.5f * W - 0.5f,
              px1 = (u1 / f.sx + 1.0f) * 0.5f * W - 0.5f;
  const float py0 = (1.0f - v1 / f.sy) * 0.5f * H - 0.5f,
              py1 = (1.0f - v0 / f.sy) * 0.5f * H - 0.5f;
  const auto clampi = [](float x, int hi) {
    return static_cast<int>(std::clamp(x, -1.0f, static_cast<float>(hi) + 1.0f));
  };
  out[0] = std::max(0, clampi(std::floor(px0), f.width) - 1);
  out[1] = std::max(0, clampi(std::floor(py0), f.height) - 1);
  out[2] = std::min(f.width - 1, clampi(std::ceil(px1), f.width) + 1);
  out[3] = std::min(f.height - 1, clampi(std::ceil(py1), f.height) + 1);
  return true;
}

inline void record(const Frame& f, int px, int py, float t, unsigned geom, unsigned inst,
                   const Eigen::Vector3f& dir) {
  const size_t p = static_cast<size_t>(py) * static_cast<size_t>(f.width) + static_cast<size_t>(px);
  if (geom == RTC_INVALID_GEOMETRY_ID) {
    if (f.ids)
      f.ids[p] = VisionSystem::kNoObject, f.depth[p] = std::numeric_limits<float>::infinity();
    return;
  }
  const uint16_t obj = f.shapes[inst].object;
  if (f.ids) f.ids[p] = obj, f.depth[p] = t;
  ++f.counts[obj];
  const int16_t s = f.slot[obj];
  if (s >= 0) {
    double* a = f.sums + 3 * s;
    a[0] += static_cast<double>(f.org.x() + t * dir.x());
    a[1] += static_cast<double>(f.org.y() + t * dir.y());
    a[2] += static_cast<double>(f.org.z() + t * dir.z());
  }
}

inline Eigen::Vector3f pixel_dir(const Frame& f, int px, int py) {
  const float u =
      (2.0f * (static_cast<float>(px) + 0.5f) / static_cast<float>(f.width) - 1.0f) * f.sx;
  const float v =
      (1.0f - 2.0f * (static_cast<float>(py) + 0.5f) / static_cast<float>(f.height)) * f.sy;
  return f.fwd + u * f.right + v * f.up;
}

template <int N>
uint64_t cast_packets(const Frame& f) {
  using P = Packet<N>;
  alignas(64) typename P::RayHit rh;
  alignas(64) int valid[N];
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;  // a tile's rays are neighbours
  uint64_t rays = 0;
  for (int ty = 0; ty < f.height; ty += P::kH) {
    for (int tx = 0; tx < f.width; tx += P::kW) {
      if (!block_wanted(f, tx, ty, P::kW, P::kH)) continue;
      for (int k = 0; k < N; ++k) {
        const int px = tx + k % P::kW, py = ty + k / P::kW;
        const bool in = px < f.width && py < f.height;
        valid[k] = in ? -1 : 0;
        const Eigen::Vector3f d = pixel_dir(f, in ? px : tx, in ? py : ty);
        rh.ray.org_x[k] = f.org.x(), rh.ray.org_y[k] = f.org.y(), rh.ray.org_z[k] = f.org.z();
        rh.ray.dir_x[k] = d.x(), rh.ray.dir_y[k] = d.y(), rh.ray.dir_z[k] = d.z();
        rh.ray.tnear[k] = 0.0f, rh.ray.tfar[k] = f.far, rh.ray.time[k] = 0.0f;
        rh.ray.mask[k] = 0xFFFFFFFFu, rh.ray.id[k] = static_cast<unsigned>(k), rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        rays += in;
      }
      P::intersect(valid, f.scene, &ctx, &rh);
      for (int k = 0; k < N; ++k) {
        if (!valid[k]) continue;
        const int px = tx + k % P::kW, py = ty + k / P::kW;
        const Eigen::Vector3f d(rh.ray.dir_x[k], rh.ray.dir_y[k], rh.ray.dir_z[k]);
        record(f, px, py, rh.ray.tfar[k], rh.hit.geomID[k], rh.hit.instID[0][k], d);
      }
    }
  }
  return rays;
}

uint64_t cast_single(const Frame& f) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  uint64_t rays = 0;
  for (int py = 0; py < f.height; ++py) {
    for (int px = 0; px < f.width; ++px) {
      if (!block_wanted(f, px, py, 1, 1)) continue;
      ++rays;
      const Eigen::Vector3f d = pixel_dir(f, px, py);
      rh.ray.org_x = f.org.x(), rh.ray.org_y = f.org.y(), rh.ray.org_z = f.org.z();
      rh.ray.dir_x = d.x(), rh.ray.dir_y = d.y(), rh.ray.dir_z = d.z();
      rh.ray.tnear = 0.0f, rh.ray.tfar = f.far, rh.ray.time = 0.0f;
      rh.ray.mask = 0xFFFFFFFFu, rh.ray.id = 0, rh.ray.flags = 0;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID, rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(f.scene, &ctx, &rh);
      record(f, px, py, rh.ray.tfar, rh.hit.geomID, rh.hit.instID[0], d);
    }
  }
  return rays;
}

std::vector<int>& scratch_rects() {
  thread_local std::vector<int> v;
  return v;
}

}  // namespace

void VisionSystem::update(int env_begin, int env_end, std::span<Pcg32> rngs) {
  IGE_ASSERT(env_begin >= 0 && env_begin <= env_end && env_end <= num_envs_,
             "vision update: env range out of bounds");
  IGE_ASSERT(rngs.size() >= static_cast<size_t>(env_end),
             "vision update: rngs must be indexed by env");
  for (int env = env_begin; env < env_end; ++env) update_env(env, rngs[static_cast<size_t>(env)]);
}

void VisionSystem::update_env(int env, Pcg32& rng) {
  IGE_ASSERT(env >= 0 && env < num_envs_, "vision update: env out of range");
  Impl& m = *impl_;
  const auto ns = static_cast<size_t>(m.num_shapes);
  const size_t nt = tracked_.size(), no = names_.size();
  const float sigma = static_cast<float>(cfg_.noise_cm * 0.01);
  auto& shapes = scratch_shapes();
  auto& sums = scratch_sums();
  sums.resize(nt * 3);
  const auto e = static_cast<size_t>(env);
  geometry_.shapes(env, shapes);
  IGE_ASSERT(shapes.size() == ns, "vision: an env's shape count changed after construction");

  // Move what moved. Comparing every pose is a few hundred bytes per env; static shapes stay
  // equal and cost no Embree call, and a scene reset that moves "static" shapes still works.
  bool dirty = !m.committed[e];
  for (size_t i = 0; i < ns; ++i) {
    const ShapeInstance& s = shapes[i];
    IGE_ASSERT(s.object < no, "vision: a shape's object id is not in object_names()");
    float* cached = &m.poses[(e * ns + i) * 7];
    RTCGeometry inst = m.instances[e * ns + i];
    const ProtoKey k = key_of(s);
    bool changed = !same_pose(cached, s);
    if (k != m.instance_key[e * ns + i]) {  // the shape changed size: point at another prototype
      rtcSetGeometryInstancedScene(inst, m.proto_for(s));
      m.instance_key[e * ns + i] = k;
      changed = true;
    }
    if (!changed) continue;
    float xfm[12];
    shape_transform(s.pos, s.quat, xfm);
    rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm);
    rtcCommitGeometry(inst);
    std::memcpy(cached, s.pos, 3 * sizeof(float));
    std::memcpy(cached + 3, s.quat, 4 * sizeof(float));
    dirty = true;
  }
  RTCScene scene = m.scenes[e];
  if (dirty) {
    rtcCommitScene(scene);
    m.committed[e] = 1;
  }

  const Camera& cam = cameras_[e];
  Frame f;
  f.scene = scene;
  f.shapes = shapes.data();
  f.width = cam.width, f.height = cam.height;
  f.far = cfg_.far;
  f.org = cam.position;
  cam.basis(f.fwd, f.right, f.up);
  f.sy = std::tan(0.5f * cam.vfov_deg * 3.14159265f / 180.0f);
  f.sx = f.sy * static_cast<float>(cam.width) / static_cast<float>(cam.height);
  f.ids = cfg_.store_images ? &ids_[e * pixels_] : nullptr;
  f.depth = cfg_.store_images ? &depth_[e * pixels_] : nullptr;
  f.counts = &counts_[e * no];
  f.slot = slot_of_object_.data();
  f.sums = sums.data();
  std::fill_n(f.counts, no, 0u);
  std::fill(sums.begin(), sums.end(), 0.0);
  if (cfg_.tracked_pixels_only) {
    auto& rects = scratch_rects();
    rects.clear();
    bool whole = false;
    for (size_t i = 0; i < ns && !whole; ++i) {
      const ShapeInstance& s = shapes[i];
      if (slot_of_object_[s.object] < 0) continue;
      int r[4];
      whole = !sphere_rect(f, s.pos, bounding_radius(s), r);
      if (!whole && r[0] <= r[2] && r[1] <= r[3]) rects.insert(rects.end(), r, r + 4);
    }
    if (!whole) {
      static const int kNoRect = 0;  // no tracked shape in view: a non-null list of none
      f.rects = rects.empty() ? &kNoRect : rects.data();
      f.num_rects = static_cast<int>(rects.size() / 4);
    }
  }

  switch (cfg_.packet) {
    case 16:
      rays_[e] += cast_packets<16>(f);
      break;
    case 8:
      rays_[e] += cast_packets<8>(f);
      break;
    case 4:
      rays_[e] += cast_packets<4>(f);
      break;
    default:
      rays_[e] += cast_single(f);
      break;
  }
  if (f.rects)  // untracked objects were seen only in part: no count rather than a partial one
    for (size_t o = 0; o < no; ++o)
      if (slot_of_object_[o] < 0) f.counts[o] = 0;

  // Perception. Every tracked object draws its noise whether or not it is seen, in tracked
  // order, so an env's stream does not depend on what its camera saw.
  for (size_t j = 0; j < nt; ++j) {
    const uint16_t obj = tracked_[j];
    const ShapeInstance* anchor = nullptr;
    for (size_t i = 0; i < ns && !anchor; ++i)
      if (shapes[i].object == obj) anchor = &shapes[i];
    const float nx = static_cast<float>(rng.normal()), ny = static_cast<float>(rng.normal()),
                nz = static_cast<float>(rng.normal());
    float* p = &perceived_[(e * nt + j) * 3];
    if (anchor) {
      float a[3] = {anchor->pos[0], anchor->pos[1], anchor->pos[2]};
      const float* off = &anchor_offset_[3 * j];
      if (off[0] != 0.0f || off[1] != 0.0f || off[2] != 0.0f) {
        float rot[12];
        shape_transform(anchor->pos, anchor->quat, rot);
        for (int r = 0; r < 3; ++r)
          a[r] += rot[r] * off[0] + rot[3 + r] * off[1] + rot[6 + r] * off[2];
      }
      p[0] = a[0] + sigma * nx;
      p[1] = a[1] + sigma * ny;
      p[2] = a[2] + sigma * nz;
    } else {  // the object has no shape in this env: nothing to perceive
      p[0] = p[1] = p[2] = std::numeric_limits<float>::quiet_NaN();
    }
    const uint32_t c = f.counts[obj];
    float* cen = &centroid_[(e * nt + j) * 3];
    for (int a = 0; a < 3; ++a)
      cen[a] = c ? static_cast<float>(sums[3 * j + static_cast<size_t>(a)] / c)
                 : std::numeric_limits<float>::quiet_NaN();
    if (c >= min_pixels_u()) {
      std::copy(p, p + 3, &last_seen_[(e * nt + j) * 3]);
      seen_[e * nt + j] = 1;
    }
  }
}

// An id image as colours: each object id its own hue (golden-ratio steps round the colour
// wheel, so neighbouring ids differ), background black. RGBA rows top-down.
void colour_ids(std::span<const uint16_t> ids, std::vector<uint8_t>& rgba) {
  rgba.resize(ids.size() * 4);
  for (size_t i = 0; i < ids.size(); ++i) {
    uint8_t* p = &rgba[4 * i];
    p[3] = 255;
    if (ids[i] == VisionSystem::kNoObject) {
      p[0] = p[1] = p[2] = 0;
      continue;
    }
    float h = std::fmod(0.618034f * static_cast<float>(ids[i] + 1), 1.0f) * 6.0f;
    float x = 1.0f - std::abs(std::fmod(h, 2.0f) - 1.0f);
    float r = 0, g = 0, b = 0;
    switch (static_cast<int>(h)) {
      case 0:
        r = 1, g = x;
        break;
      case 1:
        r = x, g = 1;
        break;
      case 2:
        g = 1, b = x;
        break;
      case 3:
        g = x, b = 1;
        break;
      case 4:
        r = x, b = 1;
        break;
      default:
        r = 1, b = x;
        break;
    }
    p[0] = static_cast<uint8_t>(40 + 215 * r);
    p[1] = static_cast<uint8_t>(40 + 215 * g);
    p[2] = static_cast<uint8_t>(40 + 215 * b);
  }
}

}  // namespace ige::vision
