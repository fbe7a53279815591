#include "engine/shape_mesh.hpp"

#include <cmath>

#include "engine/error.hpp"

namespace ige {

ShapeMesh box_mesh() {
  ShapeMesh m;
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      int u = (axis + 1) % 3, v = (axis + 2) % 3;
      uint32_t base = static_cast<uint32_t>(m.vertices.size());
      const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& c : corners) {
        MeshVertex vx{};
        vx.pos[axis] = static_cast<float>(sign);
        vx.pos[u] = c[0] * static_cast<float>(sign);  // keeps the winding counter-clockwise outside
        vx.pos[v] = c[1];
        vx.normal[axis] = static_cast<float>(sign);
        m.vertices.push_back(vx);
      }
      for (uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(base + i);
    }
  return m;
}

ShapeMesh sphere_mesh(int stacks, int slices) {
  IGE_ASSERT(stacks >= 2 && slices >= 3, "sphere_mesh: at least 2 stacks and 3 slices");
  ShapeMesh m;
  for (int i = 0; i <= stacks; ++i) {
    float th = static_cast<float>(M_PI) * static_cast<float>(i) / static_cast<float>(stacks);
    for (int j = 0; j <= slices; ++j) {
      float ph =
          2.0f * static_cast<float>(M_PI) * static_cast<float>(j) / static_cast<float>(slices);
      float x = std::sin(th) * std::cos(ph), y = std::sin(th) * std::sin(ph), z = std::cos(th);
      m.vertices.push_back(MeshVertex{{x, y, z}, {x, y, z}});
    }
  }
  // Quad (i, j) spans latitudes i, i + 1 and longitudes j, j + 1; at a pole one of its two
  // triangles has two corners on the pole and no area.
  const uint32_t row = static_cast<uint32_t>(slices + 1);
  for (uint32_t i = 0; i < static_cast<uint32_t>(stacks); ++i)
    for (uint32_t j = 0; j < static_cast<uint32_t>(slices); ++j) {
      uint32_t a = i * row + j, b = a + row;
      for (uint32_t k : {a, b, a + 1, a + 1, b, b + 1}) m.indices.push_back(k);
    }
  return m;
}

ShapeMesh cylinder_mesh(int slices) {
  IGE_ASSERT(slices >= 3, "cylinder_mesh: at least 3 slices");
  ShapeMesh m;
  for (int j = 0; j <= slices; ++j) {
    float ph = 2.0f * static_cast<float>(M_PI) * static_cast<float>(j) / static_cast<float>(slices);
    float x = std::cos(ph), y = std::sin(ph);
    m.vertices.push_back(MeshVertex{{x, y, -1}, {x, y, 0}});
    m.vertices.push_back(MeshVertex{{x, y, 1}, {x, y, 0}});
  }
  for (uint32_t j = 0; j < static_cast<uint32_t>(slices); ++j) {
    uint32_t a = 2 * j;
    for (uint32_t k : {a, a + 2, a + 1, a + 1, a + 2, a + 3}) m.indices.push_back(k);
  }
  for (int sign = -1; sign <= 1; sign += 2) {
    uint32_t centre = static_cast<uint32_t>(m.vertices.size());
    float z = static_cast<float>(sign);
    m.vertices.push_back(MeshVertex{{0, 0, z}, {0, 0, z}});
    for (int j = 0; j <= slices; ++j) {
      float ph =
          2.0f * static_cast<float>(M_PI) * static_cast<float>(j) / static_cast<float>(slices);
      m.vertices.push_back(MeshVertex{{std::cos(ph), std::sin(ph), z}, {0, 0, z}});
    }
    for (uint32_t j = 0; j < static_cast<uint32_t>(slices); ++j) {
      uint32_t a = centre + 1 + j;
      if (sign > 0) {
        for (uint32_t k : {centre, a, a + 1}) m.indices.push_back(k);
      } else {
        for (uint32_t k : {centre, a + 1, a}) m.indices.push_back(k);
      }
    }
  }
  return m;
}

}  // namespace ige
