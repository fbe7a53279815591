#pragma once
/// Triangle meshes of the primitive shapes (engine/geometry.hpp's ShapeKind), the one mesh
/// builder of the tree: render uploads them as its instanced prototypes, vision hands the boxes'
/// and cylinders' triangles to Embree (its spheres and capsules are exact Embree primitives).
///
/// Each mesh is the unit shape in its own frame, scaled per instance by the shape's size: the
/// box [-1, 1]^3 (scale: half extents), the sphere of radius 1, the cylinder of radius 1 with z
/// in [-1, 1] (scale: radius, radius, half height). Triangles are wound counter-clockwise seen
/// from outside, every mesh is closed, and normals are per vertex: flat on the box's faces and
/// the cylinder's caps, smooth on the sphere and the cylinder's side (so a vertex on an edge
/// appears once per face it belongs to).
#include <cstdint>
#include <vector>

namespace ige {

struct MeshVertex {
  float pos[3];
  float normal[3];  ///< unit, outwards
};

struct ShapeMesh {
  std::vector<MeshVertex> vertices;
  std::vector<uint32_t> indices;  ///< three per triangle
};

/// The unit box: 4 vertices and 2 triangles per face.
ShapeMesh box_mesh();
/// The unit sphere on a latitude-longitude grid of `stacks` x `slices` quads (>= 2 and >= 3).
ShapeMesh sphere_mesh(int stacks, int slices);
/// The unit cylinder with `slices` flat sides (>= 3). The widest gap between the polygon and the
/// circle is 1 - cos(pi / slices) of the radius.
ShapeMesh cylinder_mesh(int slices);

}  // namespace ige
