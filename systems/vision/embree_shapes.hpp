#pragma once
/// How vision hands a shape to Embree, in plain types (the engine's VisionSystem and the bench's
/// raw-Embree twins build their primitives with these): boxes and cylinders as triangles of the
/// tree's one mesh builder (engine/shape_mesh.hpp) scaled to the shape's size; spheres and
/// capsules are exact Embree primitives (sphere points, round linear curves) and have no
/// triangles.
#include <cstdint>
#include <vector>

#include "engine/geometry.hpp"

namespace ige::vision {

/// Sides of a cylinder's polygon: the widest gap between the 32-gon and the circle is
/// r * (1 - cos(pi / 32)) = 0.5 % of the radius (0.1 mm on a 2 cm radius).
constexpr int kCylinderSlices = 32;

/// Appends the shape-frame triangles of a box or cylinder of `size`: xyz triples to `verts`,
/// index triples (offset by the vertices already there) to `tris`. Returns false (and appends
/// nothing) for other kinds.
bool append_shape_triangles(ShapeKind kind, const float size[3], std::vector<float>& verts,
                            std::vector<uint32_t>& tris);

/// The 3x4 column-major rigid transform (rotation from the unit quaternion x, y, z, w, then
/// translation) that Embree's RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR expects.
void shape_transform(const float pos[3], const float quat[4], float out[12]);

}  // namespace ige::vision
