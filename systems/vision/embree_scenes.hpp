#pragma once
/// Vision's Embree state (internal to systems/vision): one device, one prototype scene per
/// distinct (kind, size) shape, built once with the best tree, and per env a top-level scene of
/// one instance per shape, moved and committed only when a shape moved. What the ray caster
/// (ray_cast.hpp) traces.
#include <embree3/rtcore.h>

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include "engine/geometry.hpp"

namespace ige::vision {

class EmbreeScenes {
 public:
  /// Prototypes for every shape of every env (so none is built during a step), then the per-env
  /// scenes. Every env must list as many shapes as env 0 and only object ids below
  /// `num_objects`. Throws UsageError otherwise, RuntimeFailure when Embree fails.
  EmbreeScenes(const SceneGeometry& geometry, int num_envs, size_t num_objects);
  ~EmbreeScenes();
  EmbreeScenes(const EmbreeScenes&) = delete;
  EmbreeScenes& operator=(const EmbreeScenes&) = delete;

  size_t num_shapes() const { return num_shapes_; }
  /// Moves env `env`'s instances to `shapes` (its current list) where they moved or changed
  /// size, commits the scene when anything did, and returns it for tracing.
  RTCScene sync(int env, const std::vector<ShapeInstance>& shapes);
  /// Embree's memory, prototypes and per-env scenes (bytes, from its memory monitor).
  int64_t embree_bytes() const { return embree_bytes_.load(); }
  /// This object's own per-instance bookkeeping (bytes).
  size_t bookkeeping_bytes() const;

 private:
  using ProtoKey = std::tuple<uint8_t, float, float, float>;
  static ProtoKey key_of(const ShapeInstance& s);
  static void on_error(void* self, RTCError code, const char* str);
  static bool on_memory(void* self, ssize_t bytes, bool post);
  RTCScene make_proto(const ShapeInstance& s);
  RTCScene proto_for(const ShapeInstance& s);

  RTCDevice device_ = nullptr;
  std::atomic<int64_t> embree_bytes_{0};
  std::mutex error_mutex_;  // Embree may report from any thread
  std::string error_;

  std::mutex proto_mutex_;  // guards protos_ for the rare prototype made after construction
  std::map<ProtoKey, RTCScene> protos_;

  size_t num_shapes_ = 0, num_objects_ = 0;
  std::vector<RTCScene> scenes_;        // per env
  std::vector<RTCGeometry> instances_;  // [env * num_shapes + shape]
  std::vector<ProtoKey> instance_key_;  // prototype each instance points at
  std::vector<float> poses_;            // [env][shape][7]: the pose last given to Embree
  std::vector<uint8_t> committed_;      // per env: its scene has been committed once
};

}  // namespace ige::vision
