#include "systems/vision/embree_scenes.hpp"

#include <algorithm>
#include <cstring>
#include <limits>

#include "engine/error.hpp"
#include "systems/vision/embree_shapes.hpp"

namespace ige::vision {
namespace {

bool same_pose(const float* cached, const ShapeInstance& s) {
  return std::memcmp(cached, s.pos, 3 * sizeof(float)) == 0 &&
         std::memcmp(cached + 3, s.quat, 4 * sizeof(float)) == 0;
}

}  // namespace

EmbreeScenes::ProtoKey EmbreeScenes::key_of(const ShapeInstance& s) {
  // Only the size fields the kind reads, so unused fields cannot split prototypes.
  switch (s.kind) {
    case ShapeKind::kBox:
      return {0, s.size[0], s.size[1], s.size[2]};
    case ShapeKind::kSphere:
      return {1, s.size[0], 0, 0};
    case ShapeKind::kCapsule:
      return {2, s.size[0], 0, s.size[2]};
    case ShapeKind::kCylinder:
      return {3, s.size[0], 0, s.size[2]};
  }
  return {};
}

void EmbreeScenes::on_error(void* self, RTCError code, const char* str) {
  auto* me = static_cast<EmbreeScenes*>(self);
  std::lock_guard<std::mutex> lock(me->error_mutex_);
  if (me->error_.empty())
    me->error_ = "Embree error " + std::to_string(static_cast<int>(code)) + ": " + (str ? str : "");
}

bool EmbreeScenes::on_memory(void* self, ssize_t bytes, bool /*post*/) {
  static_cast<EmbreeScenes*>(self)->embree_bytes_.fetch_add(static_cast<int64_t>(bytes),
                                                            std::memory_order_relaxed);
  return true;
}

RTCScene EmbreeScenes::make_proto(const ShapeInstance& s) {
  RTCScene scene = rtcNewScene(device_);
  // Prototypes never change: let Embree spend build time on the best tree.
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
  RTCGeometry g = nullptr;
  if (s.kind == ShapeKind::kSphere) {
    // Embree's sphere point is an exact ray-sphere test.
    g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SPHERE_POINT);
    auto* v = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16, 1));
    v[0] = v[1] = v[2] = 0.0f, v[3] = s.size[0];
  } else if (s.kind == ShapeKind::kCapsule) {
    // A round linear curve of constant radius is a cylinder capped by two spheres: a capsule,
    // exactly. One segment, no neighbours, so both end spheres are drawn.
    g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE);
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
    append_shape_triangles(s.kind, s.size, verts, tris);
    g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0,
                                                          RTC_FORMAT_FLOAT3, 12, verts.size() / 3));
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

RTCScene EmbreeScenes::proto_for(const ShapeInstance& s) {
  std::lock_guard<std::mutex> lock(proto_mutex_);
  auto [it, fresh] = protos_.try_emplace(key_of(s), nullptr);
  if (fresh) it->second = make_proto(s);
  return it->second;
}

EmbreeScenes::EmbreeScenes(const SceneGeometry& geometry, int num_envs, size_t num_objects)
    : num_objects_(num_objects) {
#if defined(__SANITIZE_THREAD__)
  // Under ThreadSanitizer Embree builds on the calling thread: its TBB workers (libtbb and
  // libembree3 are not built with TSan) take a new device's builds through hand-offs TSan cannot
  // see, so a worker started for an earlier device read the next device's config strings as a
  // race (22 December, test_scenes). The trees and rays are the same; only the build is serial.
  device_ = rtcNewDevice("verbose=0,threads=1");
#else
  device_ = rtcNewDevice("verbose=0");
#endif
  if (!device_)
    throw RuntimeFailure("vision: Embree device failed to start (error " +
                         std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(device_, &EmbreeScenes::on_error, this);
  rtcSetDeviceMemoryMonitorFunction(device_, &EmbreeScenes::on_memory, this);

  std::vector<ShapeInstance> shapes;
  geometry.shapes(0, shapes);
  num_shapes_ = shapes.size();
  for (int e = 0; e < num_envs; ++e) {
    if (e > 0) geometry.shapes(e, shapes);
    if (shapes.size() != num_shapes_)
      throw UsageError("vision: env " + std::to_string(e) + " lists " +
                       std::to_string(shapes.size()) + " shapes, env 0 lists " +
                       std::to_string(num_shapes_) + "; every env must list the same shapes");
    for (const auto& s : shapes) {
      if (s.object >= num_objects)
        throw UsageError("vision: env " + std::to_string(e) + " has a shape of object " +
                         std::to_string(s.object) + " but the scene names only " +
                         std::to_string(num_objects) + " objects");
      proto_for(s);
    }
  }
  const auto ne = static_cast<size_t>(num_envs), ns = num_shapes_;
  scenes_.assign(ne, nullptr);
  instances_.assign(ne * ns, nullptr);
  instance_key_.assign(ne * ns, ProtoKey{});
  poses_.assign(ne * ns * 7, std::numeric_limits<float>::quiet_NaN());
  committed_.assign(ne, 0);
  for (size_t e = 0; e < ne; ++e) {
    geometry.shapes(static_cast<int>(e), shapes);
    RTCScene scene = rtcNewScene(device_);
    // The top level holds one instance per shape and is rebuilt whenever something moved, so a
    // fast build matters more than the last bit of tree quality (measured: bench README).
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_LOW);
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_DYNAMIC);
    for (size_t i = 0; i < ns; ++i) {
      RTCGeometry inst = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(inst, proto_for(shapes[i]));
      rtcAttachGeometryByID(scene, inst, static_cast<unsigned>(i));
      instances_[e * ns + i] = inst;
      instance_key_[e * ns + i] = key_of(shapes[i]);
    }
    scenes_[e] = scene;
  }
  if (!error_.empty()) throw RuntimeFailure("vision: " + error_);
}

EmbreeScenes::~EmbreeScenes() {
  for (RTCGeometry g : instances_)
    if (g) rtcReleaseGeometry(g);
  for (RTCScene s : scenes_)
    if (s) rtcReleaseScene(s);
  for (auto& [k, s] : protos_) rtcReleaseScene(s);
  if (device_) rtcReleaseDevice(device_);
}

RTCScene EmbreeScenes::sync(int env, const std::vector<ShapeInstance>& shapes) {
  const auto e = static_cast<size_t>(env), ns = num_shapes_;
  IGE_ASSERT(shapes.size() == ns, "vision: an env's shape count changed after construction");
  // Move what moved. Comparing every pose is a few hundred bytes per env; static shapes stay
  // equal and cost no Embree call, and a scene reset that moves "static" shapes still works.
  bool dirty = !committed_[e];
  for (size_t i = 0; i < ns; ++i) {
    const ShapeInstance& s = shapes[i];
    IGE_ASSERT(s.object < num_objects_, "vision: a shape's object id is not in object_names()");
    float* cached = &poses_[(e * ns + i) * 7];
    RTCGeometry inst = instances_[e * ns + i];
    const ProtoKey k = key_of(s);
    bool changed = !same_pose(cached, s);
    if (k != instance_key_[e * ns + i]) {  // the shape changed size: point at another prototype
      rtcSetGeometryInstancedScene(inst, proto_for(s));
      instance_key_[e * ns + i] = k;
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
  RTCScene scene = scenes_[e];
  if (dirty) {
    rtcCommitScene(scene);
    committed_[e] = 1;
  }
  return scene;
}

size_t EmbreeScenes::bookkeeping_bytes() const {
  return poses_.size() * sizeof(float) +
         instances_.size() * (sizeof(RTCGeometry) + sizeof(ProtoKey));
}

}  // namespace ige::vision
