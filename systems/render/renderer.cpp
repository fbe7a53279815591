#include "systems/render/renderer.hpp"

// OSMesa's library exports the GL 4.5 core entry points; the prototypes come from glcorearb.h.
#define GL_GLEXT_PROTOTYPES 1
#include <GL/glcorearb.h>
#include <GL/osmesa.h>

#include <cmath>
#include <cstddef>
#include <vector>

#include "engine/error.hpp"

namespace ige::render {
namespace {

// Lighting is computed per vertex (Gouraud): llvmpipe runs the fragment shader for every pixel on
// the CPU, so a fragment shader that only writes its interpolated colour is what keeps a
// 640 x 480 frame cheap. For flat faces (boxes, caps) under the directional key light the result
// equals per-pixel lighting; spheres and cylinders are tessellated finely enough that it looks
// the same.
constexpr const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 i_quat;   // x, y, z, w
layout(location = 3) in vec3 i_pos;
layout(location = 4) in vec3 i_scale;
layout(location = 5) in vec3 i_rgb;
uniform mat4 u_view_proj;
uniform vec3 u_key_dir;
uniform vec3 u_eye;
uniform vec4 u_weights;   // ambient, key, head, orthographic (1: the eye is at infinity)
uniform vec3 u_view_dir;  // towards the eye, for orthographic views
out vec3 v_colour;
vec3 qrot(vec4 q, vec3 v) { return v + 2.0 * cross(q.xyz, cross(q.xyz, v) + q.w * v); }
void main() {
  vec3 world = i_pos + qrot(i_quat, i_scale * a_pos);
  // Normals of a scaled mesh transform by the inverse scale (the inverse transpose of R * S).
  vec3 n = normalize(qrot(i_quat, a_normal / max(i_scale, vec3(1e-6))));
  vec3 to_eye = u_weights.w > 0.5 ? u_view_dir : normalize(u_eye - world);
  float l = u_weights.x + u_weights.y * max(dot(n, u_key_dir), 0.0) +
            u_weights.z * max(dot(n, to_eye), 0.0);
  v_colour = min(i_rgb * l, vec3(1.0));
  gl_Position = u_view_proj * vec4(world, 1.0);
}
)";

constexpr const char* kFragmentShader = R"(#version 330 core
in vec3 v_colour;
out vec4 o_colour;
void main() { o_colour = vec4(v_colour, 1.0); }
)";

struct Vertex {
  float pos[3], normal[3];
};

/// Per-shape data for the instanced draw (locations 2..5 of the vertex shader).
struct Instance {
  float quat[4], pos[3], scale[3], rgb[3];
};
static_assert(sizeof(Instance) == 13 * sizeof(float));

struct Mesh {
  std::vector<Vertex> vertices;
  std::vector<uint32_t> indices;
};

// Unit cube [-1, 1]^3 with one normal per face (flat shading), so a box's size is its half extents.
Mesh make_box() {
  Mesh m;
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      int u = (axis + 1) % 3, v = (axis + 2) % 3;
      uint32_t base = static_cast<uint32_t>(m.vertices.size());
      const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& c : corners) {
        Vertex vx{};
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

// Unit sphere, latitude-longitude grid, smooth normals.
Mesh make_sphere(int stacks, int slices) {
  Mesh m;
  for (int i = 0; i <= stacks; ++i) {
    float th = static_cast<float>(M_PI) * static_cast<float>(i) / static_cast<float>(stacks);
    for (int j = 0; j <= slices; ++j) {
      float ph =
          2.0f * static_cast<float>(M_PI) * static_cast<float>(j) / static_cast<float>(slices);
      float x = std::sin(th) * std::cos(ph), y = std::sin(th) * std::sin(ph), z = std::cos(th);
      m.vertices.push_back(Vertex{{x, y, z}, {x, y, z}});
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

// Unit cylinder: radius 1, z in [-1, 1], smooth sides and flat caps.
Mesh make_cylinder(int slices) {
  Mesh m;
  for (int j = 0; j <= slices; ++j) {
    float ph = 2.0f * static_cast<float>(M_PI) * static_cast<float>(j) / static_cast<float>(slices);
    float x = std::cos(ph), y = std::sin(ph);
    m.vertices.push_back(Vertex{{x, y, -1}, {x, y, 0}});
    m.vertices.push_back(Vertex{{x, y, 1}, {x, y, 0}});
  }
  for (uint32_t j = 0; j < static_cast<uint32_t>(slices); ++j) {
    uint32_t a = 2 * j;
    for (uint32_t k : {a, a + 2, a + 1, a + 1, a + 2, a + 3}) m.indices.push_back(k);
  }
  for (int sign = -1; sign <= 1; sign += 2) {
    uint32_t centre = static_cast<uint32_t>(m.vertices.size());
    float z = static_cast<float>(sign);
    m.vertices.push_back(Vertex{{0, 0, z}, {0, 0, z}});
    for (int j = 0; j <= slices; ++j) {
      float ph =
          2.0f * static_cast<float>(M_PI) * static_cast<float>(j) / static_cast<float>(slices);
      m.vertices.push_back(Vertex{{std::cos(ph), std::sin(ph), z}, {0, 0, z}});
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

enum Proto { kBoxProto = 0, kSphereProto = 1, kCylinderProto = 2, kProtoCount = 3 };

GLuint compile(GLenum type, const char* src) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw RuntimeFailure(std::string("render: shader compile failed: ") + log);
  }
  return s;
}

}  // namespace

void check_frame_size(int width, int height) {
  if (width < 1 || width > kMaxFrameSize)
    throw UsageError("--width must be 1 to " + std::to_string(kMaxFrameSize) + " pixels, got " +
                     std::to_string(width));
  if (height < 1 || height > kMaxFrameSize)
    throw UsageError("--height must be 1 to " + std::to_string(kMaxFrameSize) + " pixels, got " +
                     std::to_string(height));
}

struct Renderer::Impl {
  int width = 0, height = 0;
  OSMesaContext ctx = nullptr;
  std::vector<uint8_t> frame;  // RGBA8, OSMesa renders into it
  std::string description;
  GLuint program = 0;
  GLint u_view_proj = -1, u_key_dir = -1, u_eye = -1, u_weights = -1, u_view_dir = -1;
  GLuint vao[kProtoCount] = {}, vbo[kProtoCount] = {}, ibo[kProtoCount] = {},
         inst[kProtoCount] = {};
  GLsizei index_count[kProtoCount] = {};
  size_t inst_capacity[kProtoCount] = {};
  std::vector<Instance> batch[kProtoCount];  // reused every frame: no allocation once warm
  float background[3] = {0.16f, 0.17f, 0.19f};

  void make_current() {
    if (!OSMesaMakeCurrent(ctx, frame.data(), GL_UNSIGNED_BYTE, width, height))
      throw RuntimeFailure("render: OSMesaMakeCurrent failed");
  }

  void upload(Proto p, const Mesh& m) {
    glBindVertexArray(vao[p]);
    glBindBuffer(GL_ARRAY_BUFFER, vbo[p]);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.vertices.size() * sizeof(Vertex)),
                 m.vertices.data(), GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                          reinterpret_cast<void*>(offsetof(Vertex, normal)));
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo[p]);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER,
                 static_cast<GLsizeiptr>(m.indices.size() * sizeof(uint32_t)), m.indices.data(),
                 GL_STATIC_DRAW);
    index_count[p] = static_cast<GLsizei>(m.indices.size());
    glBindBuffer(GL_ARRAY_BUFFER, inst[p]);
    const GLint sizes[4] = {4, 3, 3, 3};
    const size_t offsets[4] = {offsetof(Instance, quat), offsetof(Instance, pos),
                               offsetof(Instance, scale), offsetof(Instance, rgb)};
    for (GLuint a = 0; a < 4; ++a) {
      glEnableVertexAttribArray(2 + a);
      glVertexAttribPointer(2 + a, sizes[a], GL_FLOAT, GL_FALSE, sizeof(Instance),
                            reinterpret_cast<void*>(offsets[a]));
      glVertexAttribDivisor(2 + a, 1);
    }
    glBindVertexArray(0);
  }
};

Renderer::Renderer(int width, int height) : impl_(std::make_unique<Impl>()) {
  check_frame_size(width, height);
  Impl& m = *impl_;
  m.width = width;
  m.height = height;
  m.frame.assign(static_cast<size_t>(width) * static_cast<size_t>(height) * 4, 0);
  const int attrs[] = {OSMESA_FORMAT,
                       OSMESA_RGBA,
                       OSMESA_DEPTH_BITS,
                       24,
                       OSMESA_STENCIL_BITS,
                       0,
                       OSMESA_PROFILE,
                       OSMESA_CORE_PROFILE,
                       OSMESA_CONTEXT_MAJOR_VERSION,
                       3,
                       OSMESA_CONTEXT_MINOR_VERSION,
                       3,
                       0};
  m.ctx = OSMesaCreateContextAttribs(attrs, nullptr);
  if (!m.ctx)
    throw RuntimeFailure(
        "render: OSMesa could not create an OpenGL 3.3 core context (is libosmesa6 installed?)");
  m.make_current();
  m.description = std::string(reinterpret_cast<const char*>(glGetString(GL_VERSION))) + ", " +
                  reinterpret_cast<const char*>(glGetString(GL_RENDERER));

  GLuint vs = compile(GL_VERTEX_SHADER, kVertexShader);
  GLuint fs = compile(GL_FRAGMENT_SHADER, kFragmentShader);
  m.program = glCreateProgram();
  glAttachShader(m.program, vs);
  glAttachShader(m.program, fs);
  glLinkProgram(m.program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(m.program, GL_LINK_STATUS, &ok);
  if (!ok) throw RuntimeFailure("render: shader link failed");
  m.u_view_proj = glGetUniformLocation(m.program, "u_view_proj");
  m.u_key_dir = glGetUniformLocation(m.program, "u_key_dir");
  m.u_eye = glGetUniformLocation(m.program, "u_eye");
  m.u_weights = glGetUniformLocation(m.program, "u_weights");
  m.u_view_dir = glGetUniformLocation(m.program, "u_view_dir");

  glGenVertexArrays(kProtoCount, m.vao);
  glGenBuffers(kProtoCount, m.vbo);
  glGenBuffers(kProtoCount, m.ibo);
  glGenBuffers(kProtoCount, m.inst);
  m.upload(kBoxProto, make_box());
  m.upload(kSphereProto, make_sphere(12, 20));
  m.upload(kCylinderProto, make_cylinder(20));

  glViewport(0, 0, width, height);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  // Every prototype is closed and wound counter-clockwise seen from outside, so back faces can go:
  // half the fragments llvmpipe would otherwise shade and then hide.
  glEnable(GL_CULL_FACE);
  glCullFace(GL_BACK);
  glFrontFace(GL_CCW);
}

Renderer::~Renderer() {
  Impl& m = *impl_;
  if (!m.ctx) return;
  if (OSMesaMakeCurrent(m.ctx, m.frame.data(), GL_UNSIGNED_BYTE, m.width, m.height)) {
    glDeleteBuffers(kProtoCount, m.inst);
    glDeleteBuffers(kProtoCount, m.ibo);
    glDeleteBuffers(kProtoCount, m.vbo);
    glDeleteVertexArrays(kProtoCount, m.vao);
    glDeleteProgram(m.program);
  }
  OSMesaDestroyContext(m.ctx);
}

void Renderer::set_background(float r, float g, float b) {
  impl_->background[0] = r, impl_->background[1] = g, impl_->background[2] = b;
}
int Renderer::width() const {
  return impl_->width;
}
int Renderer::height() const {
  return impl_->height;
}
const uint8_t* Renderer::rgba() const {
  return impl_->frame.data();
}
const std::string& Renderer::gl_description() const {
  return impl_->description;
}

std::array<uint8_t, 3> Renderer::pixel(int x, int y) const {
  IGE_ASSERT(x >= 0 && x < impl_->width && y >= 0 && y < impl_->height, "pixel outside the frame");
  const uint8_t* p =
      impl_->frame.data() + (static_cast<size_t>(impl_->height - 1 - y) * impl_->width + x) * 4;
  return {p[0], p[1], p[2]};
}

void Renderer::draw(std::span<const ShapeInstance> shapes, const Camera& camera,
                    const Lighting& lighting) {
  Impl& m = *impl_;
  // Another Renderer may have taken this thread's context since the last frame.
  if (OSMesaGetCurrentContext() != m.ctx) m.make_current();

  for (auto& b : m.batch) b.clear();
  for (const ShapeInstance& s : shapes) {
    Instance in;
    for (int k = 0; k < 4; ++k) in.quat[k] = s.quat[k];
    for (int k = 0; k < 3; ++k) in.pos[k] = s.pos[k], in.rgb[k] = s.rgb[k];
    switch (s.kind) {
      case ShapeInstance::Kind::kBox:
        for (int k = 0; k < 3; ++k) in.scale[k] = s.size[k];
        m.batch[kBoxProto].push_back(in);
        break;
      case ShapeInstance::Kind::kSphere:
        in.scale[0] = in.scale[1] = in.scale[2] = s.size[0];
        m.batch[kSphereProto].push_back(in);
        break;
      case ShapeInstance::Kind::kCylinder:
        in.scale[0] = in.scale[1] = s.size[0];
        in.scale[2] = s.size[2];
        m.batch[kCylinderProto].push_back(in);
        break;
      case ShapeInstance::Kind::kCapsule: {
        // A capsule = its cylinder plus a sphere at each end of the local z axis.
        in.scale[0] = in.scale[1] = s.size[0];
        in.scale[2] = s.size[2];
        m.batch[kCylinderProto].push_back(in);
        const float* q = s.quat;
        // The local z axis in world: third column of the rotation matrix of q.
        float ax[3] = {2 * (q[0] * q[2] + q[3] * q[1]), 2 * (q[1] * q[2] - q[3] * q[0]),
                       1 - 2 * (q[0] * q[0] + q[1] * q[1])};
        Instance cap = in;
        cap.scale[0] = cap.scale[1] = cap.scale[2] = s.size[0];
        for (int sign = -1; sign <= 1; sign += 2) {
          for (int k = 0; k < 3; ++k)
            cap.pos[k] = s.pos[k] + static_cast<float>(sign) * s.size[2] * ax[k];
          m.batch[kSphereProto].push_back(cap);
        }
        break;
      }
    }
  }

  const float aspect = static_cast<float>(m.width) / static_cast<float>(m.height);
  float vp[16];
  view_projection(camera, aspect, vp);
  float view_dir[3] = {camera.eye[0] - camera.target[0], camera.eye[1] - camera.target[1],
                       camera.eye[2] - camera.target[2]};
  float len =
      std::sqrt(view_dir[0] * view_dir[0] + view_dir[1] * view_dir[1] + view_dir[2] * view_dir[2]);
  for (float& v : view_dir) v = len > 0 ? v / len : 0.0f;
  float kd[3] = {lighting.key_dir[0], lighting.key_dir[1], lighting.key_dir[2]};
  float kl = std::sqrt(kd[0] * kd[0] + kd[1] * kd[1] + kd[2] * kd[2]);
  for (float& v : kd) v = kl > 0 ? v / kl : 0.0f;

  glClearColor(m.background[0], m.background[1], m.background[2], 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glUseProgram(m.program);
  glUniformMatrix4fv(m.u_view_proj, 1, GL_FALSE, vp);
  glUniform3fv(m.u_key_dir, 1, kd);
  glUniform3fv(m.u_eye, 1, camera.eye);
  glUniform3fv(m.u_view_dir, 1, view_dir);
  glUniform4f(m.u_weights, lighting.ambient, lighting.key, lighting.head,
              camera.projection == Camera::Projection::kOrthographic ? 1.0f : 0.0f);
  for (int p = 0; p < kProtoCount; ++p) {
    const auto& b = m.batch[p];
    if (b.empty()) continue;
    glBindBuffer(GL_ARRAY_BUFFER, m.inst[p]);
    const GLsizeiptr bytes = static_cast<GLsizeiptr>(b.size() * sizeof(Instance));
    if (b.size() > m.inst_capacity[p]) {
      // Grow to the next power of two so a scene's steady state never reallocates.
      size_t cap = 1;
      while (cap < b.size()) cap *= 2;
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(cap * sizeof(Instance)), nullptr,
                   GL_STREAM_DRAW);
      m.inst_capacity[p] = cap;
    }
    glBufferSubData(GL_ARRAY_BUFFER, 0, bytes, b.data());
    glBindVertexArray(m.vao[p]);
    glDrawElementsInstanced(GL_TRIANGLES, m.index_count[p], GL_UNSIGNED_INT, nullptr,
                            static_cast<GLsizei>(b.size()));
  }
  glBindVertexArray(0);
  glFinish();  // OSMesa's frame buffer is complete only once GL has finished
  if (glGetError() != GL_NO_ERROR) throw RuntimeFailure("render: OpenGL reported an error");
}

}  // namespace ige::render
