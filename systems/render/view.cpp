#include "systems/render/view.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "engine/error.hpp"

namespace ige::render {
namespace {

// Half extents of a shape's world-axis-aligned box, from its rotation matrix R: a box spans
// sum_j |R_ij| h_j along axis i; a disc of radius r with axis a spans r * sqrt(1 - a_i^2).
void half_extents(const ShapeInstance& s, float out[3]) {
  Eigen::Quaternionf q(s.quat[3], s.quat[0], s.quat[1], s.quat[2]);
  Eigen::Matrix3f r = q.normalized().toRotationMatrix();
  for (int i = 0; i < 3; ++i) {
    float a = std::abs(r(i, 2)), disc = std::sqrt(std::max(0.0f, 1.0f - a * a));
    switch (s.kind) {
      case ShapeKind::kBox:
        out[i] = std::abs(r(i, 0)) * s.size[0] + std::abs(r(i, 1)) * s.size[1] + a * s.size[2];
        break;
      case ShapeKind::kSphere:
        out[i] = s.size[0];
        break;
      case ShapeKind::kCapsule:
        out[i] = a * s.size[2] + s.size[0];
        break;
      case ShapeKind::kCylinder:
        out[i] = a * s.size[2] + disc * s.size[0];
        break;
    }
  }
}

}  // namespace

Bounds bounds_of(std::span<const ShapeInstance> shapes,
                 std::span<const ShapeInstance::Category> categories) {
  Bounds b;
  for (const auto& s : shapes) {
    if (!categories.empty() &&
        std::find(categories.begin(), categories.end(), s.category) == categories.end())
      continue;
    float ext[3];
    half_extents(s, ext);
    for (int k = 0; k < 3; ++k) {
      float lo = s.pos[k] - ext[k], hi = s.pos[k] + ext[k];
      b.lo[k] = b.empty ? lo : std::min(b.lo[k], lo);
      b.hi[k] = b.empty ? hi : std::max(b.hi[k], hi);
    }
    b.empty = false;
  }
  return b;
}

Camera top_down(float x0, float y0, float x1, float y1, float z_top) {
  Camera c;
  c.projection = Camera::Projection::kOrthographic;
  float cx = 0.5f * (x0 + x1), cy = 0.5f * (y0 + y1);
  c.eye[0] = cx, c.eye[1] = cy, c.eye[2] = z_top;
  c.target[0] = cx, c.target[1] = cy, c.target[2] = 0.0f;
  c.up[0] = 0, c.up[1] = 1, c.up[2] = 0;
  c.ortho_half_width = 0.5f * (x1 - x0);
  c.ortho_half_height = 0.5f * (y1 - y0);
  c.near_plane = 0.0f;
  c.far_plane = 2.0f * z_top;
  return c;
}

Camera frame_bounds(const Bounds& b, const float from_dir[3], float fov_y_deg, float aspect) {
  Eigen::Vector3f lo(b.lo[0], b.lo[1], b.lo[2]), hi(b.hi[0], b.hi[1], b.hi[2]);
  Eigen::Vector3f dir = Eigen::Vector3f(from_dir[0], from_dir[1], from_dir[2]).normalized();
  // The camera basis: right s, up u, looking along -dir (as view_projection builds it).
  Eigen::Vector3f f = -dir, up = Eigen::Vector3f::UnitZ();
  Eigen::Vector3f s = f.cross(up);
  if (s.squaredNorm() < 1e-12f) s = f.cross(Eigen::Vector3f::UnitY());
  s.normalize();
  Eigen::Vector3f u = s.cross(f);
  // A small margin: fit into a slightly narrower frustum.
  const float tan_v = std::tan(0.5f * fov_y_deg * static_cast<float>(M_PI) / 180.0f) / 1.04f;
  const float tan_h = tan_v * aspect;
  // The tightest fit with this orientation: each side plane of the frustum touches the corner
  // that sticks out most towards it. With a corner at lateral a = p.s, height c = p.u and depth
  // coordinate d = p.dir, the right plane is a + tan_h d = const; the eye sits where the left and
  // right planes meet (and the top and bottom ones), the farther back of the two pairs.
  float right = -1e30f, left = -1e30f, top = -1e30f, bottom = -1e30f;
  for (int i = 0; i < 8; ++i) {
    Eigen::Vector3f p((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                      (i & 4) ? hi.z() : lo.z());
    float a = p.dot(s), c = p.dot(u), d = p.dot(dir);
    right = std::max(right, a + tan_h * d), left = std::max(left, -a + tan_h * d);
    top = std::max(top, c + tan_v * d), bottom = std::max(bottom, -c + tan_v * d);
  }
  const float a_eye = 0.5f * (right - left), c_eye = 0.5f * (top - bottom);
  const float d_eye = std::max((right + left) / (2 * tan_h), (top + bottom) / (2 * tan_v));
  Eigen::Vector3f eye = a_eye * s + c_eye * u + d_eye * dir;
  Eigen::Vector3f centre = 0.5f * (lo + hi);
  const float radius = std::max(0.5f * (hi - lo).norm(), 1e-3f);
  const float dist = std::max(d_eye - centre.dot(dir), 1e-3f);  // eye to the centre's depth
  Eigen::Vector3f target = eye - dist * dir;
  Camera cam;
  cam.projection = Camera::Projection::kPerspective;
  cam.fov_y_deg = fov_y_deg;
  for (int k = 0; k < 3; ++k) cam.eye[k] = eye[k], cam.target[k] = target[k];
  cam.near_plane = std::max(1e-3f, dist - 1.5f * radius);
  cam.far_plane = dist + 1.5f * radius;
  return cam;
}

namespace {

// The floor: 0.75 m (a lab bench's height) under the lowest shape, 12 m square, blue-grey. The far
// plane moves back to take it in (depth precision is ample at these distances).
void add_floor(std::span<const ShapeInstance> shapes, View& v) {
  Bounds all = bounds_of(shapes);
  ShapeInstance floor;
  floor.kind = ShapeKind::kBox;
  floor.category = ShapeInstance::Category::kScenery;
  floor.size[0] = 6.0f, floor.size[1] = 6.0f, floor.size[2] = 0.005f;
  floor.pos[0] = 0.5f * (all.lo[0] + all.hi[0]);
  floor.pos[1] = 0.5f * (all.lo[1] + all.hi[1]);
  floor.pos[2] = all.lo[2] - 0.75f - floor.size[2];
  floor.rgb[0] = 0.38f, floor.rgb[1] = 0.42f, floor.rgb[2] = 0.50f;
  v.backdrop.push_back(floor);
  float far = v.camera.far_plane;
  for (int i = 0; i < 8; ++i) {
    float dx = floor.pos[0] + ((i & 1) ? 6.0f : -6.0f) - v.camera.eye[0];
    float dy = floor.pos[1] + ((i & 2) ? 6.0f : -6.0f) - v.camera.eye[1];
    float dz = ((i & 4) ? all.hi[2] : floor.pos[2]) - v.camera.eye[2];
    far = std::max(far, std::sqrt(dx * dx + dy * dy + dz * dz));
  }
  v.camera.far_plane = far;
  v.camera.near_plane = std::min(v.camera.near_plane, 0.05f);
}

ShapeInstance flat(float x0, float y0, float x1, float y1, float z, const float rgb[3]) {
  ShapeInstance s;
  s.kind = ShapeKind::kBox;
  s.category = ShapeInstance::Category::kScenery;
  s.size[0] = 0.5f * (x1 - x0), s.size[1] = 0.5f * (y1 - y0), s.size[2] = 0.001f;
  s.pos[0] = 0.5f * (x0 + x1), s.pos[1] = 0.5f * (y0 + y1), s.pos[2] = z;
  for (int k = 0; k < 3; ++k) s.rgb[k] = rgb[k];
  return s;
}

}  // namespace

View default_view(std::span<const ShapeInstance> shapes, float aspect, int height_px) {
  using Cat = ShapeInstance::Category;
  View v;
  const Cat cells[] = {Cat::kGridCell};
  const Cat grid[] = {Cat::kGridCell, Cat::kHazard, Cat::kGoal};
  Bounds g = bounds_of(shapes, grid);
  if (!bounds_of(shapes, cells).empty) {
    Bounds all = bounds_of(shapes);
    // Square cells: widen the shorter side of the view to the frame's aspect, grid centred.
    float x0 = g.lo[0], x1 = g.hi[0], y0 = g.lo[1], y1 = g.hi[1];
    const float w = x1 - x0, h = y1 - y0;
    if (w / h < aspect) {
      const float extra = 0.5f * (h * aspect - w);
      x0 -= extra, x1 += extra;
    } else if (w / h > aspect) {
      const float extra = 0.5f * (w / aspect - h);
      y0 -= extra, y1 += extra;
    }
    v.camera = top_down(x0, y0, x1, y1, std::max(1.0f, 2.0f * all.hi[2] + 1.0f));
    v.lighting.key_dir[0] = 0, v.lighting.key_dir[1] = 0, v.lighting.key_dir[2] = 1;
    v.lighting.specular = 0;
    v.lighting.shadows = false;
    v.lighting.antialias = false;
    v.grid_cols = static_cast<int>(std::lround(w));
    v.grid_rows = static_cast<int>(std::lround(h));
    // Grid lines (dark, about a tenth of a cell, 1 pixel at least) between the cells, drawn over
    // the cells and under the agent; only where a cell is 6 pixels or more.
    const float cell_px = height_px > 0 ? static_cast<float>(height_px) / (y1 - y0) : 0.0f;
    const float z_cells = 0.5f * (g.lo[2] + g.hi[2]) + 0.012f;
    if (cell_px >= 6.0f) {
      const float line = std::max(1.0f / cell_px, 0.06f) * 0.5f;
      const float rgb[3] = {0.55f, 0.57f, 0.62f};
      for (int c = 0; c <= v.grid_cols; ++c) {
        const float x = g.lo[0] + static_cast<float>(c);
        v.backdrop.push_back(flat(x - line, g.lo[1], x + line, g.hi[1], z_cells, rgb));
      }
      for (int r = 0; r <= v.grid_rows; ++r) {
        const float y = g.lo[1] + static_cast<float>(r);
        v.backdrop.push_back(flat(g.lo[0], y - line, g.hi[0], y + line, z_cells, rgb));
      }
    }
    // The goal: a gold ring inside its cell (under the agent, which covers it on arrival).
    const Cat goal[] = {Cat::kGoal};
    Bounds gb = bounds_of(shapes, goal);
    if (!gb.empty) {
      const float gold[3] = {1.0f, 0.78f, 0.05f};
      const float x0g = gb.lo[0], x1g = gb.hi[0], y0g = gb.lo[1], y1g = gb.hi[1];
      const float t = 0.14f * std::min(x1g - x0g, y1g - y0g), in = 0.08f * (x1g - x0g);
      const float z = z_cells + 0.004f;
      v.backdrop.push_back(flat(x0g + in, y0g + in, x1g - in, y0g + in + t, z, gold));
      v.backdrop.push_back(flat(x0g + in, y1g - in - t, x1g - in, y1g - in, z, gold));
      v.backdrop.push_back(flat(x0g + in, y0g + in, x0g + in + t, y1g - in, z, gold));
      v.backdrop.push_back(flat(x1g - in - t, y0g + in, x1g - in, y1g - in, z, gold));
    }
    return v;
  }
  return preset_view("default", shapes, aspect, height_px);
}

View preset_view(const std::string& name, std::span<const ShapeInstance> shapes, float aspect,
                 int height_px) {
  using Cat = ShapeInstance::Category;
  float from[3];
  if (name == "default") {
    // From behind the robot's left shoulder (robots face +x in our scenes), above: the arm and
    // what it works on stay in view instead of hiding behind the workspace's furniture.
    from[0] = -1.0f, from[1] = -1.2f, from[2] = 1.5f;
  } else if (name == "front") {
    from[0] = 1.0f, from[1] = -0.25f, from[2] = 0.7f;
  } else if (name == "side") {
    from[0] = 0.05f, from[1] = -1.0f, from[2] = 0.45f;
  } else if (name == "top") {
    from[0] = 0.0f, from[1] = -0.02f, from[2] = 1.0f;
  } else {
    throw UsageError("--camera: unknown camera '" + name +
                     "'; allowed: default, front, side, top, robot");
  }
  View v;
  const Cat cells[] = {Cat::kGridCell};
  if (!bounds_of(shapes, cells).empty) {
    if (name != "default" && name != "top")
      throw UsageError("--camera " + name +
                       ": a grid world is drawn from above only (default or top)");
    return default_view(shapes, aspect, height_px);
  }
  const Cat workspace[] = {Cat::kActor, Cat::kTaskObject, Cat::kGoal};
  Bounds w = bounds_of(shapes, workspace);
  if (w.empty) w = bounds_of(shapes);
  if (w.empty) return v;  // nothing to frame: the default camera
  v.camera = frame_bounds(w, from, 45.0f, aspect);
  add_floor(shapes, v);
  return v;
}

void view_projection(const Camera& c, float aspect, float out[16]) {
  const Eigen::Vector3f eye(c.eye[0], c.eye[1], c.eye[2]);
  Eigen::Vector3f f, s, u;
  camera_basis(c, f, s, u);
  Eigen::Matrix4f view = Eigen::Matrix4f::Identity();
  view.block<1, 3>(0, 0) = s.transpose();
  view.block<1, 3>(1, 0) = u.transpose();
  view.block<1, 3>(2, 0) = -f.transpose();
  view(0, 3) = -s.dot(eye);
  view(1, 3) = -u.dot(eye);
  view(2, 3) = f.dot(eye);

  Eigen::Matrix4f proj = Eigen::Matrix4f::Zero();
  const float n = c.near_plane, fa = c.far_plane;
  if (c.projection == Camera::Projection::kOrthographic) {
    proj(0, 0) = 1.0f / c.ortho_half_width;
    proj(1, 1) = 1.0f / c.ortho_half_height;
    proj(2, 2) = -2.0f / (fa - n);
    proj(2, 3) = -(fa + n) / (fa - n);
    proj(3, 3) = 1.0f;
  } else {
    float t = 1.0f / std::tan(0.5f * c.fov_y_deg * static_cast<float>(M_PI) / 180.0f);
    proj(0, 0) = t / aspect;
    proj(1, 1) = t;
    proj(2, 2) = -(fa + n) / (fa - n);
    proj(2, 3) = -2.0f * fa * n / (fa - n);
    proj(3, 2) = -1.0f;
  }
  Eigen::Map<Eigen::Matrix4f> result(out);
  result = proj * view;
}

}  // namespace ige::render
