#include "bench/vision_bench.hpp"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "engine/camera.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "systems/vision/embree_shapes.hpp"

namespace ige::bench {
namespace {

using Clock = std::chrono::steady_clock;

// The flat twin refits its moving primitives (true) or rebuilds its scene (false); see RawFlat.
constexpr bool kFlatRefit = false;

using Kind = ShapeKind;

// The scene as the bench shows it to both sides: the wrapped scene's shapes, with the dynamic
// ones lifted 0.1 mm on odd frames, so every frame moves them.
class NudgedGeometry : public SceneGeometry {
 public:
  explicit NudgedGeometry(const SceneGeometry& base) : base_(base) {}
  void shapes(int env, std::vector<ShapeInstance>& out) const override {
    base_.shapes(env, out);
    if (frame_ & 1)
      for (auto& s : out)
        if (s.dynamic) s.pos[2] += 1e-4f;
  }
  std::vector<std::string> object_names() const override { return base_.object_names(); }
  void set_frame(int f) { frame_ = f; }

 private:
  const SceneGeometry& base_;
  int frame_ = 0;
};

// Both twins' camera: the pixel rays of a w x h image of `cam` (as vision::pixel_ray gives them)
// in 4x4 tiles of rtcIntersect16 packets; `object(rh, k)` names the object lane k hit.
template <class ObjectOf>
void cast_image(RTCScene scene, const Camera& cam, int w, int h, uint16_t* ids, float* depth,
                ObjectOf object) {
  Eigen::Vector3f f, r, u;
  camera_basis(cam, f, r, u);
  const float sy = std::tan(0.5f * cam.fov_y_deg * 3.14159265f / 180.0f);
  const float sx = sy * static_cast<float>(w) / static_cast<float>(h);
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int valid[16];
  for (int ty = 0; ty < h; ty += 4)
    for (int tx = 0; tx < w; tx += 4) {
      for (int k = 0; k < 16; ++k) {
        int px = tx + (k & 3), py = ty + (k >> 2);
        valid[k] = px < w && py < h ? -1 : 0;
        if (!valid[k]) px = tx, py = ty;
        const float uu =
            (2.0f * (static_cast<float>(px) + 0.5f) / static_cast<float>(w) - 1.0f) * sx;
        const float vv =
            (1.0f - 2.0f * (static_cast<float>(py) + 0.5f) / static_cast<float>(h)) * sy;
        const Eigen::Vector3f dir = f + uu * r + vv * u;
        rh.ray.org_x[k] = cam.eye[0], rh.ray.org_y[k] = cam.eye[1], rh.ray.org_z[k] = cam.eye[2];
        rh.ray.dir_x[k] = dir.x(), rh.ray.dir_y[k] = dir.y(), rh.ray.dir_z[k] = dir.z();
        rh.ray.tnear[k] = cam.near_plane, rh.ray.tfar[k] = cam.far_plane, rh.ray.time[k] = 0;
        rh.ray.mask[k] = 0xFFFFFFFFu, rh.ray.id[k] = 0, rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, scene, &ctx, &rh);
      for (int k = 0; k < 16; ++k) {
        if (!valid[k]) continue;
        const size_t p = static_cast<size_t>(ty + (k >> 2)) * static_cast<size_t>(w) +
                         static_cast<size_t>(tx + (k & 3));
        if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) {
          ids[p] = vision::VisionSystem::kNoObject;
          depth[p] = std::numeric_limits<float>::infinity();
        } else {
          ids[p] = object(rh, k);
          depth[p] = rh.ray.tfar[k];
        }
      }
    }
}

// The first twin: the same two-level structure as VisionSystem (one prototype scene per shape,
// one instance per shape per env, a top-level scene per env) in plain Embree calls: no pose
// cache, no counts; every frame sets every dynamic instance's transform.
class RawInstanced {
 public:
  RawInstanced(const SceneGeometry& geo, int envs, const Camera& cam, int width, int height)
      : geo_(geo), cam_(cam), w_(width), h_(height) {
    device_ = rtcNewDevice("verbose=0");
    if (!device_) throw RuntimeFailure("vision bench: Embree device failed to start");
    rtcSetDeviceMemoryMonitorFunction(device_, &RawInstanced::on_memory, this);
    std::vector<ShapeInstance> shapes;
    const size_t pixels = static_cast<size_t>(w_) * static_cast<size_t>(h_);
    ids_.assign(static_cast<size_t>(envs) * pixels, 0);
    depth_.assign(static_cast<size_t>(envs) * pixels, 0.0f);
    for (int e = 0; e < envs; ++e) {
      geo_.shapes(e, shapes);
      Env env;
      env.scene = rtcNewScene(device_);
      rtcSetSceneBuildQuality(env.scene, RTC_BUILD_QUALITY_LOW);
      rtcSetSceneFlags(env.scene, RTC_SCENE_FLAG_DYNAMIC);
      for (size_t i = 0; i < shapes.size(); ++i) {
        RTCGeometry inst = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_INSTANCE);
        rtcSetGeometryInstancedScene(inst, proto(shapes[i]));
        rtcAttachGeometryByID(env.scene, inst, static_cast<unsigned>(i));
        env.instances.push_back(inst);
      }
      env.objects.assign(shapes.size(), 0);
      envs_.push_back(std::move(env));
    }
  }
  ~RawInstanced() {
    for (auto& e : envs_) {
      for (RTCGeometry g : e.instances) rtcReleaseGeometry(g);
      rtcReleaseScene(e.scene);
    }
    for (auto& p : protos_) rtcReleaseScene(p.second);
    rtcReleaseDevice(device_);
  }
  void frame(int env, std::vector<ShapeInstance>& shapes) {
    Env& d = envs_[static_cast<size_t>(env)];
    geo_.shapes(env, shapes);
    for (size_t i = 0; i < shapes.size(); ++i) {
      const ShapeInstance& s = shapes[i];
      d.objects[i] = s.object;
      if (!s.dynamic && d.built) continue;
      float m[12];
      vision::shape_transform(s.pos, s.quat, m);
      rtcSetGeometryTransform(d.instances[i], 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, m);
      rtcCommitGeometry(d.instances[i]);
    }
    rtcCommitScene(d.scene);
    d.built = true;
    const size_t pixels = static_cast<size_t>(w_) * static_cast<size_t>(h_);
    cast_image(d.scene, cam_, w_, h_, &ids_[static_cast<size_t>(env) * pixels],
               &depth_[static_cast<size_t>(env) * pixels],
               [&](const RTCRayHit16& rh, int k) { return d.objects[rh.hit.instID[0][k]]; });
  }
  double bytes_per_env() const {
    const auto embree_env_bytes = static_cast<double>(embree_bytes_.load() - proto_bytes_);
    return embree_env_bytes / static_cast<double>(envs_.size()) +
           static_cast<double>(ids_.size() * sizeof(uint16_t) + depth_.size() * sizeof(float)) /
               static_cast<double>(envs_.size());
  }
  std::vector<uint16_t> ids_;
  std::vector<float> depth_;

 private:
  struct Env {
    RTCScene scene = nullptr;
    std::vector<RTCGeometry> instances;
    std::vector<uint16_t> objects;
    bool built = false;
  };
  RTCScene proto(const ShapeInstance& s) {
    const auto key = std::make_tuple(static_cast<int>(s.kind), s.size[0], s.size[1], s.size[2]);
    auto it = protos_.find(key);
    if (it != protos_.end()) return it->second;
    const int64_t before = embree_bytes_.load();
    RTCScene scene = rtcNewScene(device_);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry g;
    if (s.kind == Kind::kSphere) {
      g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SPHERE_POINT);
      auto* v = static_cast<float*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16, 1));
      v[0] = v[1] = v[2] = 0, v[3] = s.size[0];
    } else if (s.kind == Kind::kCapsule) {
      g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE);
      auto* v = static_cast<float*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16, 2));
      v[0] = v[1] = 0, v[2] = -s.size[2], v[3] = s.size[0];
      v[4] = v[5] = 0, v[6] = s.size[2], v[7] = s.size[0];
      *static_cast<unsigned*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT, 4, 1)) = 0;
      *static_cast<unsigned char*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_FLAGS, 0, RTC_FORMAT_UCHAR, 1, 1)) = 0;
    } else {
      std::vector<float> verts;
      std::vector<uint32_t> tris;
      vision::append_shape_triangles(s.kind, s.size, verts, tris);
      g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
      std::copy(verts.begin(), verts.end(),
                static_cast<float*>(rtcSetNewGeometryBuffer(
                    g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, verts.size() / 3)));
      std::copy(tris.begin(), tris.end(),
                static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
                    g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, tris.size() / 3)));
    }
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
    proto_bytes_ += embree_bytes_.load() - before;
    protos_[key] = scene;
    return scene;
  }
  static bool on_memory(void* self, ssize_t bytes, bool) {
    static_cast<RawInstanced*>(self)->embree_bytes_.fetch_add(static_cast<int64_t>(bytes),
                                                              std::memory_order_relaxed);
    return true;
  }

  const SceneGeometry& geo_;
  Camera cam_;
  int w_, h_;
  RTCDevice device_ = nullptr;
  std::map<std::tuple<int, float, float, float>, RTCScene> protos_;
  std::vector<Env> envs_;
  std::atomic<int64_t> embree_bytes_{0};
  int64_t proto_bytes_ = 0;
};

// The second twin: per env one flat Embree scene in world coordinates. Its primitives are split
// into six geometries, {triangles (boxes, cylinders), sphere points, round curves (capsules)} x
// {static, dynamic}: the static ones are written once; the dynamic ones are rewritten every frame
// and the scene rebuilt (build quality low), or, with `refit`, their trees refitted
// (RTC_BUILD_QUALITY_REFIT). On the ROMAN geometry (16 envs, 1 thread) the two gave the same
// speed relative to twin 1 in the same run (0.60 rebuilt; 0.45 to 0.60 refitted); rebuilding is
// kept because a refitted tree degrades when things move far, as the arm does in a decision.
class RawFlat {
 public:
  RawFlat(const SceneGeometry& geo, int envs, const Camera& cam, int width, int height, bool refit)
      : geo_(geo), envs_(envs), cam_(cam), w_(width), h_(height) {
    device_ = rtcNewDevice("verbose=0");
    if (!device_) throw RuntimeFailure("vision bench: Embree device failed to start");
    rtcSetDeviceMemoryMonitorFunction(device_, &RawFlat::on_memory, this);
    std::vector<ShapeInstance> shapes;
    geo_.shapes(0, shapes);
    ns_ = shapes.size();
    slot_.assign(ns_, 0);
    for (size_t i = 0; i < ns_; ++i) {
      const ShapeInstance& s = shapes[i];
      const int type = s.kind == Kind::kSphere ? 1 : s.kind == Kind::kCapsule ? 2 : 0;
      Group& g = groups_[type + (s.dynamic ? 3 : 0)];
      g.shapes.push_back(static_cast<uint32_t>(i));
      if (type == 0) {
        const size_t tris_before = g.tris.size();
        g.first_vert.push_back(g.local_verts.size() / 3);
        vision::append_shape_triangles(s.kind, s.size, g.local_verts, g.tris);
        g.prim_shape.insert(g.prim_shape.end(), (g.tris.size() - tris_before) / 3,
                            static_cast<uint32_t>(i));
      } else {
        g.prim_shape.push_back(static_cast<uint32_t>(i));
      }
    }
    for (Group& g : groups_) g.first_vert.push_back(g.local_verts.size() / 3);
    const size_t pixels = static_cast<size_t>(w_) * static_cast<size_t>(h_);
    ids_.assign(static_cast<size_t>(envs) * pixels, 0);
    depth_.assign(static_cast<size_t>(envs) * pixels, 0.0f);
    for (int e = 0; e < envs; ++e) {
      Env env;
      env.scene = rtcNewScene(device_);
      rtcSetSceneFlags(env.scene, RTC_SCENE_FLAG_DYNAMIC);
      if (!refit) rtcSetSceneBuildQuality(env.scene, RTC_BUILD_QUALITY_LOW);
      for (int gi = 0; gi < 6; ++gi) {
        const Group& g = groups_[gi];
        if (g.shapes.empty()) continue;
        const int type = gi % 3;
        RTCGeometry geom;
        if (type == 0) {
          geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
          rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12,
                                  g.local_verts.size() / 3);
          auto* t = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
              geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, g.tris.size() / 3));
          std::copy(g.tris.begin(), g.tris.end(), t);
        } else if (type == 1) {
          geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SPHERE_POINT);
          rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16,
                                  g.shapes.size());
        } else {
          geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE);
          rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16,
                                  2 * g.shapes.size());
          auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
              geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT, 4, g.shapes.size()));
          auto* fl = static_cast<unsigned char*>(rtcSetNewGeometryBuffer(
              geom, RTC_BUFFER_TYPE_FLAGS, 0, RTC_FORMAT_UCHAR, 1, g.shapes.size()));
          for (size_t c = 0; c < g.shapes.size(); ++c)
            idx[c] = static_cast<unsigned>(2 * c), fl[c] = 0;
        }
        if (gi >= 3 && refit) rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_REFIT);
        rtcAttachGeometryByID(env.scene, geom, static_cast<unsigned>(gi));
        env.geoms[gi] = geom;
      }
      env.objects.assign(ns_, 0);
      envs_data_.push_back(env);
    }
  }
  ~RawFlat() {
    for (auto& e : envs_data_) {
      for (RTCGeometry g : e.geoms)
        if (g) rtcReleaseGeometry(g);
      rtcReleaseScene(e.scene);
    }
    rtcReleaseDevice(device_);
  }

  // One env's frame: rewrite the dynamic primitives (all of them on the first frame), update the
  // scene, cast 4x4 tiles of 16-ray packets, write ids and depths.
  void frame(int env, std::vector<ShapeInstance>& shapes) {
    Env& d = envs_data_[static_cast<size_t>(env)];
    geo_.shapes(env, shapes);
    for (size_t i = 0; i < ns_; ++i) d.objects[i] = shapes[i].object;
    for (int gi = 0; gi < 6; ++gi) {
      const Group& g = groups_[gi];
      if (g.shapes.empty() || (gi < 3 && d.built)) continue;
      auto* v =
          static_cast<float*>(rtcGetGeometryBufferData(d.geoms[gi], RTC_BUFFER_TYPE_VERTEX, 0));
      for (size_t j = 0; j < g.shapes.size(); ++j) {
        const ShapeInstance& s = shapes[g.shapes[j]];
        if (gi % 3 == 1) {
          v[4 * j] = s.pos[0], v[4 * j + 1] = s.pos[1], v[4 * j + 2] = s.pos[2],
                v[4 * j + 3] = s.size[0];
          continue;
        }
        float m[12];
        vision::shape_transform(s.pos, s.quat, m);
        if (gi % 3 == 2) {
          for (int end = 0; end < 2; ++end) {
            const float z = end ? s.size[2] : -s.size[2];
            float* c = v + 4 * (2 * j + static_cast<size_t>(end));
            c[0] = m[9] + m[6] * z, c[1] = m[10] + m[7] * z, c[2] = m[11] + m[8] * z,
            c[3] = s.size[0];
          }
          continue;
        }
        for (size_t k = g.first_vert[j]; k < g.first_vert[j + 1]; ++k) {
          const float* l = &g.local_verts[3 * k];
          float* w = v + 3 * k;
          for (int r = 0; r < 3; ++r)
            w[r] = m[9 + r] + m[r] * l[0] + m[3 + r] * l[1] + m[6 + r] * l[2];
        }
      }
      rtcUpdateGeometryBuffer(d.geoms[gi], RTC_BUFFER_TYPE_VERTEX, 0);
      rtcCommitGeometry(d.geoms[gi]);
    }
    rtcCommitScene(d.scene);
    d.built = true;

    const size_t pixels = static_cast<size_t>(w_) * static_cast<size_t>(h_);
    cast_image(d.scene, cam_, w_, h_, &ids_[static_cast<size_t>(env) * pixels],
               &depth_[static_cast<size_t>(env) * pixels], [&](const RTCRayHit16& rh, int k) {
                 return d.objects[groups_[rh.hit.geomID[k]].prim_shape[rh.hit.primID[k]]];
               });
  }

  std::vector<uint16_t> ids_;
  std::vector<float> depth_;
  double bytes_per_env() const {
    return (static_cast<double>(embree_bytes_.load()) +
            static_cast<double>(ids_.size() * sizeof(uint16_t) + depth_.size() * sizeof(float))) /
           envs_;
  }

 private:
  struct Group {
    std::vector<uint32_t> shapes;      // shapes in this geometry, in order
    std::vector<uint32_t> prim_shape;  // primitive -> shape
    std::vector<float> local_verts;    // triangle groups: every shape's local mesh
    std::vector<uint32_t> tris;
    std::vector<size_t> first_vert;  // triangle groups: shape j's vertices [j], [j + 1])
  };
  struct Env {
    RTCScene scene = nullptr;
    RTCGeometry geoms[6] = {};
    std::vector<uint16_t> objects;  // object of each shape in this env
    bool built = false;
  };
  static bool on_memory(void* self, ssize_t bytes, bool) {
    static_cast<RawFlat*>(self)->embree_bytes_.fetch_add(static_cast<int64_t>(bytes),
                                                         std::memory_order_relaxed);
    return true;
  }

  const SceneGeometry& geo_;
  int envs_;
  Camera cam_;
  int w_, h_;
  RTCDevice device_ = nullptr;
  size_t ns_ = 0;
  std::vector<uint32_t> slot_;
  Group groups_[6];
  std::vector<Env> envs_data_;
  std::atomic<int64_t> embree_bytes_{0};
};

}  // namespace

VisionBenchResult bench_vision(const SceneGeometry& geometry, int envs, int threads,
                               const vision::VisionConfig& cfg, int frames, int repeats) {
  if (envs < 1) throw UsageError("--envs must be >= 1");
  if (threads < 1) throw UsageError("--threads must be >= 1");
  VisionBenchResult r;
  r.envs = envs, r.threads = threads;
  r.width = cfg.width, r.height = cfg.height;
  const double rays_per_frame = static_cast<double>(envs) * r.width * r.height;
  r.frames = frames > 0 ? frames : std::max(3, static_cast<int>(4e6 / rays_per_frame));

  NudgedGeometry geo(geometry);
  Executor exec(threads);
  vision::VisionSystem vis(geo, envs, cfg);
  RawInstanced raw_inst(geo, envs, cfg.camera, cfg.width, cfg.height);
  RawFlat raw_flat(geo, envs, cfg.camera, cfg.width, cfg.height, kFlatRefit);
  // One shape list per env for the twins, grown once, reused across frames.
  std::vector<std::vector<ShapeInstance>> scratch(static_cast<size_t>(envs));

  // Each side runs the same frames (the same nudges); sides alternate within a repeat so a
  // busy neighbour on the machine slows all of them alike; best of `repeats`.
  double best[3] = {1e300, 1e300, 1e300};
  int frame = 0;
  for (int rep = 0; rep < repeats; ++rep) {
    for (int side = 0; side < 3; ++side) {
      const auto t0 = Clock::now();
      for (int f = 0; f < r.frames; ++f) {
        geo.set_frame(frame + f);
        if (side == 0) {
          vis.update_all(exec);
        } else {
          exec.parallel_for(envs, 1, [&](int b, int e) {
            for (int i = b; i < e; ++i) {
              if (side == 1)
                raw_inst.frame(i, scratch[static_cast<size_t>(i)]);
              else
                raw_flat.frame(i, scratch[static_cast<size_t>(i)]);
            }
          });
        }
      }
      best[side] = std::min(best[side], std::chrono::duration<double>(Clock::now() - t0).count());
    }
    frame += r.frames;
  }
  const double rays = rays_per_frame * r.frames;
  r.rays_per_s = rays / best[0];
  r.instanced_baseline_rays_per_s = rays / best[1];
  r.flat_baseline_rays_per_s = rays / best[2];
  r.baseline_rays_per_s = std::max(r.instanced_baseline_rays_per_s, r.flat_baseline_rays_per_s);
  r.vision_ratio = r.rays_per_s / r.baseline_rays_per_s;
  r.bytes_per_env = vis.bytes_per_env();
  r.baseline_bytes_per_env = r.instanced_baseline_rays_per_s >= r.flat_baseline_rays_per_s
                                 ? raw_inst.bytes_per_env()
                                 : raw_flat.bytes_per_env();
  r.hash = vis.state_hash();

  // All sides saw the same last frame; compare the engine's images with each twin's.
  size_t mismatch = 0, total = 0;
  for (const auto* twin : {&raw_inst.ids_, &raw_flat.ids_}) {
    const auto& twin_depth = twin == &raw_inst.ids_ ? raw_inst.depth_ : raw_flat.depth_;
    for (int e = 0; e < envs; ++e) {
      const auto ids = vis.id_image(e);
      const auto depth = vis.depth_image(e);
      const size_t base = static_cast<size_t>(e) * ids.size();
      for (size_t p = 0; p < ids.size(); ++p, ++total) {
        if (ids[p] != (*twin)[base + p]) {
          ++mismatch;
          continue;
        }
        if (ids[p] != vision::VisionSystem::kNoObject)
          r.max_depth_diff = std::max(
              r.max_depth_diff, static_cast<double>(std::abs(depth[p] - twin_depth[base + p])));
      }
    }
  }
  r.id_mismatch = total ? static_cast<double>(mismatch) / static_cast<double>(total) : 0.0;
  return r;
}

}  // namespace ige::bench
