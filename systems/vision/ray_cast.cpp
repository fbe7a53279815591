#include "systems/vision/ray_cast.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "systems/vision/vision.hpp"

namespace ige::vision {
namespace {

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
    case ShapeKind::kBox:
      return std::sqrt(s.size[0] * s.size[0] + s.size[1] * s.size[1] + s.size[2] * s.size[2]);
    case ShapeKind::kSphere:
      return s.size[0];
    case ShapeKind::kCapsule:
      return s.size[0] + s.size[2];
    case ShapeKind::kCylinder:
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

inline void record(const Frame& f, int px, int py, float t, unsigned geom, unsigned inst) {
  const size_t p = static_cast<size_t>(py) * static_cast<size_t>(f.width) + static_cast<size_t>(px);
  if (geom == RTC_INVALID_GEOMETRY_ID) {
    if (f.ids)
      f.ids[p] = VisionSystem::kNoObject, f.depth[p] = std::numeric_limits<float>::infinity();
    return;
  }
  const uint16_t obj = f.shapes[inst].object;
  if (f.ids) f.ids[p] = obj, f.depth[p] = t;
  ++f.counts[obj];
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
        rh.ray.tnear[k] = f.near, rh.ray.tfar[k] = f.far, rh.ray.time[k] = 0.0f;
        rh.ray.mask[k] = 0xFFFFFFFFu, rh.ray.id[k] = static_cast<unsigned>(k), rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        rays += in;
      }
      P::intersect(valid, f.scene, &ctx, &rh);
      for (int k = 0; k < N; ++k) {
        if (!valid[k]) continue;
        const int px = tx + k % P::kW, py = ty + k / P::kW;
        record(f, px, py, rh.ray.tfar[k], rh.hit.geomID[k], rh.hit.instID[0][k]);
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
      rh.ray.tnear = f.near, rh.ray.tfar = f.far, rh.ray.time = 0.0f;
      rh.ray.mask = 0xFFFFFFFFu, rh.ray.id = 0, rh.ray.flags = 0;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID, rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(f.scene, &ctx, &rh);
      record(f, px, py, rh.ray.tfar, rh.hit.geomID, rh.hit.instID[0]);
    }
  }
  return rays;
}

}  // namespace

Frame frame_of(const Camera& c, int width, int height) {
  Frame f;
  f.width = width, f.height = height;
  f.near = c.near_plane, f.far = c.far_plane;
  f.org = Eigen::Vector3f(c.eye[0], c.eye[1], c.eye[2]);
  camera_basis(c, f.fwd, f.right, f.up);
  f.sy = std::tan(0.5f * c.fov_y_deg * 3.14159265f / 180.0f);
  f.sx = f.sy * static_cast<float>(width) / static_cast<float>(height);
  return f;
}

bool tracked_rects(const Frame& f, const std::vector<ShapeInstance>& shapes,
                   const std::vector<uint8_t>& tracked, std::vector<int>& rects) {
  rects.clear();
  for (const ShapeInstance& s : shapes) {
    if (!tracked[s.object]) continue;
    int r[4];
    if (!sphere_rect(f, s.pos, bounding_radius(s), r)) return false;
    if (r[0] <= r[2] && r[1] <= r[3]) rects.insert(rects.end(), r, r + 4);
  }
  return true;
}

uint64_t cast(const Frame& f, int packet) {
  switch (packet) {
    case 16:
      return cast_packets<16>(f);
    case 8:
      return cast_packets<8>(f);
    case 4:
      return cast_packets<4>(f);
    default:
      return cast_single(f);
  }
}

}  // namespace ige::vision
