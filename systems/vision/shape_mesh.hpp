#pragma once
/// Triangle meshes of the shapes that vision draws as triangles (boxes and cylinders), in the
/// shape's local frame. Spheres and capsules are exact Embree primitives (sphere points, round
/// linear curves) and have no mesh here.
#include <cstdint>
#include <vector>

#include "engine/geometry.hpp"

namespace ige::vision {

/// Segments around a cylinder: the widest gap between the 32-gon and the circle is
/// r * (1 - cos(pi / 32)) = 0.5 % of the radius (0.1 mm on a 2 cm radius).
constexpr int kCylinderSegments = 32;

/// Appends the local-frame mesh of a box or cylinder: xyz triples to `verts`, index triples
/// (offset by the vertices already there) to `tris`. Returns false for other kinds.
bool append_shape_mesh(ShapeInstance::Kind kind, const float size[3], std::vector<float>& verts,
                       std::vector<uint32_t>& tris);

/// The 3x4 column-major rigid transform (rotation from the unit quaternion x, y, z, w, then
/// translation) that Embree's RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR expects.
void shape_transform(const float pos[3], const float quat[4], float out[12]);

}  // namespace ige::vision
