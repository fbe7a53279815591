#include "systems/vision/embree_shapes.hpp"

#include "engine/shape_mesh.hpp"

namespace ige::vision {

bool append_shape_triangles(ShapeKind kind, const float size[3], std::vector<float>& verts,
                            std::vector<uint32_t>& tris) {
  if (kind != ShapeKind::kBox && kind != ShapeKind::kCylinder) return false;
  const ShapeMesh mesh = kind == ShapeKind::kBox ? box_mesh() : cylinder_mesh(kCylinderSlices);
  // The unit mesh's scale: a box's half extents; a cylinder's radius across and half height.
  const float scale[3] = {size[0], kind == ShapeKind::kBox ? size[1] : size[0], size[2]};
  const auto base = static_cast<uint32_t>(verts.size() / 3);
  for (const MeshVertex& v : mesh.vertices)
    verts.insert(verts.end(), {v.pos[0] * scale[0], v.pos[1] * scale[1], v.pos[2] * scale[2]});
  for (uint32_t i : mesh.indices) tris.push_back(base + i);
  return true;
}

void shape_transform(const float pos[3], const float quat[4], float out[12]) {
  const float x = quat[0], y = quat[1], z = quat[2], w = quat[3];
  // Column-major: out[c * 3 + r] = R(r, c); columns 0-2 rotation, column 3 translation.
  out[0] = 1 - 2 * (y * y + z * z), out[1] = 2 * (x * y + w * z), out[2] = 2 * (x * z - w * y);
  out[3] = 2 * (x * y - w * z), out[4] = 1 - 2 * (x * x + z * z), out[5] = 2 * (y * z + w * x);
  out[6] = 2 * (x * z + w * y), out[7] = 2 * (y * z - w * x), out[8] = 1 - 2 * (x * x + y * y);
  out[9] = pos[0], out[10] = pos[1], out[11] = pos[2];
}

}  // namespace ige::vision
