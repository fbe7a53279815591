#pragma once
/// Vision throughput: VisionSystem (prototypes instanced per env, per-env top-level scenes,
/// pixel counts and visibility) against two raw twins in plain Embree calls with the same
/// primitives (triangles for boxes and cylinders, sphere points, round linear curves), the same
/// 4x4 tiles of rtcIntersect16 packets and the same id and depth images, run in the same process
/// with the same threads: (1) the same two-level instancing without the engine's layers, (2) a
/// flat world-space scene per env. vision_ratio is against the faster twin.
///
/// Every frame both sides read the shapes again with the dynamic ones nudged (0.1 mm, alternating),
/// so both pay what a moving scene costs: the engine its instance transforms and top-level
/// rebuild, the twin its vertex rewrite and full rebuild.
#include <cstdint>
#include <memory>

#include "engine/geometry.hpp"
#include "systems/vision/vision.hpp"

namespace ige::bench {

struct VisionBenchResult {
  int envs = 0, threads = 0, frames = 0, width = 0, height = 0;
  double rays_per_s = 0;  ///< VisionSystem, rays cast per second over all envs
  /// The faster of the two raw-Embree twins (rays per second): the same two-level instancing in
  /// plain calls, and a flat world-space scene per env rebuilt when its primitives move.
  double baseline_rays_per_s = 0;
  double instanced_baseline_rays_per_s = 0, flat_baseline_rays_per_s = 0;
  double vision_ratio = 0;   ///< rays_per_s / baseline_rays_per_s
  double bytes_per_env = 0;  ///< VisionSystem::bytes_per_env()
  double baseline_bytes_per_env = 0;
  uint64_t hash = 0;  ///< VisionSystem::state_hash() after the last frame
  /// Last frame, engine vs twin: pixels whose object id differs (fraction; rounding on
  /// silhouettes only) and the largest depth difference where the ids agree (metres).
  double id_mismatch = 0, max_depth_diff = 0;
};

/// Times `frames` updates of all `envs` (0: enough for about 4e6 rays, at least 3) on each side,
/// best of `repeats`. `cfg` gives the camera, the image size and the tracked objects.
VisionBenchResult bench_vision(const SceneGeometry& geometry, int envs, int threads,
                               const vision::VisionConfig& cfg = {}, int frames = 0,
                               int repeats = 3);

}  // namespace ige::bench
