// The one mesh builder (engine/shape_mesh.hpp): closed, wound outwards, with unit normals, and
// vertex for vertex the prototypes render drew before it moved here, so frames keep their bytes.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <map>
#include <vector>

#include "engine/shape_mesh.hpp"

using ige::MeshVertex;
using ige::ShapeMesh;

namespace {

// ---- render's builders as they were (systems/render/renderer.cpp before issue 39) ----------

ShapeMesh old_render_box() {
  ShapeMesh m;
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      int u = (axis + 1) % 3, v = (axis + 2) % 3;
      uint32_t base = static_cast<uint32_t>(m.vertices.size());
      const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& c : corners) {
        MeshVertex vx{};
        vx.pos[axis] = static_cast<float>(sign);
        vx.pos[u] = c[0] * static_cast<float>(sign);
        vx.pos[v] = c[1];
        vx.normal[axis] = static_cast<float>(sign);
        m.vertices.push_back(vx);
      }
      for (uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(base + i);
    }
  return m;
}

ShapeMesh old_render_sphere(int stacks, int slices) {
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
  const uint32_t row = static_cast<uint32_t>(slices + 1);
  for (uint32_t i = 0; i < static_cast<uint32_t>(stacks); ++i)
    for (uint32_t j = 0; j < static_cast<uint32_t>(slices); ++j) {
      uint32_t a = i * row + j, b = a + row;
      for (uint32_t k : {a, b, a + 1, a + 1, b, b + 1}) m.indices.push_back(k);
    }
  return m;
}

ShapeMesh old_render_cylinder(int slices) {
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

// Bit for bit: the same vertices (positions and normals) and the same index list.
void check_identical(const ShapeMesh& got, const ShapeMesh& want) {
  REQUIRE(got.vertices.size() == want.vertices.size());
  CHECK(got.indices == want.indices);
  for (size_t i = 0; i < got.vertices.size(); ++i) {
    CAPTURE(i);
    for (int k = 0; k < 3; ++k) {
      CHECK(got.vertices[i].pos[k] == want.vertices[i].pos[k]);
      CHECK(got.vertices[i].normal[k] == want.vertices[i].normal[k]);
    }
  }
}

using P = std::array<float, 3>;
P pos(const ShapeMesh& m, uint32_t i) {
  return {m.vertices[i].pos[0], m.vertices[i].pos[1], m.vertices[i].pos[2]};
}

// Volume by the divergence theorem: positive when every triangle is wound outwards.
double signed_volume(const ShapeMesh& m) {
  double v = 0;
  for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    const P a = pos(m, m.indices[t]), b = pos(m, m.indices[t + 1]), c = pos(m, m.indices[t + 2]);
    v += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
          a[2] * (b[0] * c[1] - b[1] * c[0])) /
         6.0;
  }
  return v;
}

// Closed: with vertices welded by position, every directed edge appears once and its reverse
// once (two faces meet at every edge, wound consistently).
bool closed(const ShapeMesh& m) {
  std::map<P, uint32_t> weld;
  std::vector<uint32_t> id(m.vertices.size());
  for (uint32_t i = 0; i < m.vertices.size(); ++i)
    id[i] = weld.try_emplace(pos(m, i), static_cast<uint32_t>(weld.size())).first->second;
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (size_t t = 0; t + 2 < m.indices.size(); t += 3)
    for (int k = 0; k < 3; ++k) ++edges[{id[m.indices[t + k]], id[m.indices[t + (k + 1) % 3]]}];
  for (const auto& [e, n] : edges) {
    auto back = edges.find({e.second, e.first});
    if (n != 1 || back == edges.end() || back->second != 1) return false;
  }
  return true;
}

}  // namespace

TEST_CASE("shape meshes: render's former prototypes, vertex for vertex") {
  check_identical(ige::box_mesh(), old_render_box());
  check_identical(ige::sphere_mesh(16, 28), old_render_sphere(16, 28));
  check_identical(ige::cylinder_mesh(28), old_render_cylinder(28));
  check_identical(ige::cylinder_mesh(32), old_render_cylinder(32));  // vision's slice count
}

TEST_CASE("shape meshes: closed, wound outwards, with unit normals") {
  const ShapeMesh box = ige::box_mesh();
  CHECK(box.indices.size() == 36u);
  CHECK(closed(box));
  CHECK(signed_volume(box) == doctest::Approx(8.0));
  for (int slices : {3, 28, 32}) {
    CAPTURE(slices);
    const ShapeMesh cyl = ige::cylinder_mesh(slices);
    CHECK(cyl.indices.size() == 12u * static_cast<size_t>(slices));
    // The polygon's area (n / 2 sin(2 pi / n)) times the height 2.
    const double area = 0.5 * slices * std::sin(2.0 * M_PI / slices);
    CHECK(signed_volume(cyl) == doctest::Approx(2.0 * area).epsilon(1e-5));
  }
  // The sphere's and the cylinders' seams (angle 0, and 2 pi in floats) differ by a rounding, so
  // they do not weld by position: their volumes show them closed and wound outwards.
  const ShapeMesh sphere = ige::sphere_mesh(16, 28);
  CHECK(signed_volume(sphere) == doctest::Approx(4.0 / 3.0 * M_PI).epsilon(0.03));
  for (const ShapeMesh* m : {&box, &sphere})
    for (const MeshVertex& v : m->vertices)
      CHECK(std::sqrt(v.normal[0] * v.normal[0] + v.normal[1] * v.normal[1] +
                      v.normal[2] * v.normal[2]) == doctest::Approx(1.0f));
  // Every triangle of the box faces along its vertices' normal.
  for (size_t t = 0; t < box.indices.size(); t += 3) {
    const P a = pos(box, box.indices[t]), b = pos(box, box.indices[t + 1]),
            c = pos(box, box.indices[t + 2]);
    const float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
                e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const float n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                        e1[0] * e2[1] - e1[1] * e2[0]};
    const float* vn = box.vertices[box.indices[t]].normal;
    CHECK(n[0] * vn[0] + n[1] * vn[1] + n[2] * vn[2] > 0.0f);
  }
}
