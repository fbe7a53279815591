#include "systems/render/renderer.hpp"

// OSMesa's library exports the GL 4.5 core entry points; the prototypes come from glcorearb.h.
#define GL_GLEXT_PROTOTYPES 1
#include <GL/glcorearb.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "engine/error.hpp"
#include "engine/shape_mesh.hpp"

namespace ige::render {
namespace {

// Lighting is computed per pixel (Blinn-Phong: ambient, the key light's diffuse and specular
// terms, and a head light from the eye that keeps faces turned from the key readable), and the key
// light casts shadows through a shadow map: a depth-only pass seen from the light (orthographic,
// fitted to the scene's shapes), sampled with 2 x 2 bilinear percentage-closer filtering. A grid
// world's view turns shadows and specular off, lit from the eye, so every cell shows exactly its
// colour.
constexpr const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 i_quat;   // x, y, z, w
layout(location = 3) in vec3 i_pos;
layout(location = 4) in vec3 i_scale;
layout(location = 5) in vec3 i_rgb;
uniform mat4 u_view_proj;
uniform mat4 u_light_view_proj;
out vec3 v_world;
out vec3 v_normal;
out vec3 v_rgb;
out vec4 v_light;
vec3 qrot(vec4 q, vec3 v) { return v + 2.0 * cross(q.xyz, cross(q.xyz, v) + q.w * v); }
void main() {
  vec3 world = i_pos + qrot(i_quat, i_scale * a_pos);
  // Normals of a scaled mesh transform by the inverse scale (the inverse transpose of R * S).
  v_normal = qrot(i_quat, a_normal / max(i_scale, vec3(1e-6)));
  v_world = world;
  v_rgb = i_rgb;
  v_light = u_light_view_proj * vec4(world, 1.0);
  gl_Position = u_view_proj * vec4(world, 1.0);
}
)";

constexpr const char* kFragmentShader = R"(#version 330 core
in vec3 v_world;
in vec3 v_normal;
in vec3 v_rgb;
in vec4 v_light;
uniform vec3 u_key_dir;
uniform vec3 u_eye;
uniform vec4 u_weights;   // ambient, key, head, orthographic (1: the eye is at infinity)
uniform vec3 u_view_dir;  // towards the eye, for orthographic views
uniform vec3 u_shadow;    // enabled, one shadow-map texel (uv units), specular weight
uniform sampler2DShadow u_shadow_map;
out vec4 o_colour;
void main() {
  vec3 n = normalize(v_normal);
  vec3 to_eye = u_weights.w > 0.5 ? u_view_dir : normalize(u_eye - v_world);
  float nd = dot(n, u_key_dir);
  float lit = 1.0;
  if (u_shadow.x > 0.5 && nd > 0.0) {
    vec3 p = v_light.xyz / v_light.w * 0.5 + 0.5;
    // Slope-scaled bias: surfaces grazed by the light need more to avoid self-shadowing.
    p.z -= u_shadow.y * (1.0 + 3.0 * sqrt(max(0.0, 1.0 - nd * nd)) / max(nd, 0.2));
    float t = u_shadow.y;
    lit = 0.25 * (texture(u_shadow_map, p + vec3(-t, -t, 0.0)) +
                  texture(u_shadow_map, p + vec3(t, -t, 0.0)) +
                  texture(u_shadow_map, p + vec3(-t, t, 0.0)) +
                  texture(u_shadow_map, p + vec3(t, t, 0.0)));
  }
  float diffuse = max(nd, 0.0) * lit;
  float spec = 0.0;
  if (u_shadow.z > 0.0 && nd > 0.0) {
    vec3 h = normalize(u_key_dir + to_eye);
    spec = u_shadow.z * pow(max(dot(n, h), 0.0), 48.0) * lit;
  }
  float l = u_weights.x + u_weights.y * diffuse + u_weights.z * max(dot(n, to_eye), 0.0);
  o_colour = vec4(min(v_rgb * l + vec3(spec), vec3(1.0)), 1.0);
}
)";

// The shadow pass: depth only, from the light.
constexpr const char* kDepthVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 2) in vec4 i_quat;
layout(location = 3) in vec3 i_pos;
layout(location = 4) in vec3 i_scale;
uniform mat4 u_light_view_proj;
vec3 qrot(vec4 q, vec3 v) { return v + 2.0 * cross(q.xyz, cross(q.xyz, v) + q.w * v); }
void main() { gl_Position = u_light_view_proj * vec4(i_pos + qrot(i_quat, i_scale * a_pos), 1.0); }
)";
constexpr const char* kDepthFragmentShader = R"(#version 330 core
void main() {}
)";

/// Per-shape data for the instanced draw (locations 2..5 of the vertex shader).
struct Instance {
  float quat[4], pos[3], scale[3], rgb[3];
};
static_assert(sizeof(Instance) == 13 * sizeof(float));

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

GLuint link_program(const char* vs_src, const char* fs_src) {
  GLuint vs = compile(GL_VERTEX_SHADER, vs_src);
  GLuint fs = compile(GL_FRAGMENT_SHADER, fs_src);
  GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) throw RuntimeFailure("render: shader link failed");
  return program;
}

// The shadow map's side in texels: 1024 keeps ROMAN's lab (about 2.5 m across) at 2.5 mm per
// texel, and costs llvmpipe a third of 2048's time (bench/README.md, Rendering).
constexpr int kShadowMapSize = 1024;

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
  GLuint program = 0, depth_program = 0;
  GLint u_view_proj = -1, u_light_view_proj = -1, u_key_dir = -1, u_eye = -1, u_weights = -1,
        u_view_dir = -1, u_shadow = -1, u_shadow_map = -1, u_depth_light_view_proj = -1;
  GLuint vao[kProtoCount] = {}, vbo[kProtoCount] = {}, ibo[kProtoCount] = {},
         inst[kProtoCount] = {};
  GLsizei index_count[kProtoCount] = {};
  size_t inst_capacity[kProtoCount] = {};
  std::vector<Instance> batch[kProtoCount];  // reused every frame: no allocation once warm
  float background[3] = {0.16f, 0.17f, 0.19f};
  // The shadow map (a depth texture and its framebuffer), made on the first frame that needs it.
  GLuint shadow_fbo = 0, shadow_tex = 0;
  // Multisampled colour and depth to draw into, resolved into OSMesa's buffer (0: not available).
  GLuint msaa_fbo = 0, msaa_colour = 0, msaa_depth = 0;
  int samples = 0;

  void make_current() {
    if (!OSMesaMakeCurrent(ctx, frame.data(), GL_UNSIGNED_BYTE, width, height))
      throw RuntimeFailure("render: OSMesaMakeCurrent failed");
  }

  void upload(Proto p, const ShapeMesh& m) {
    glBindVertexArray(vao[p]);
    glBindBuffer(GL_ARRAY_BUFFER, vbo[p]);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.vertices.size() * sizeof(MeshVertex)),
                 m.vertices.data(), GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex),
                          reinterpret_cast<void*>(offsetof(MeshVertex, normal)));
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

  void make_shadow_map() {
    glGenTextures(1, &shadow_tex);
    glBindTexture(GL_TEXTURE_2D, shadow_tex);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT24, kShadowMapSize, kShadowMapSize, 0,
                 GL_DEPTH_COMPONENT, GL_UNSIGNED_INT, nullptr);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    // Outside the light's frustum nothing casts a shadow: the border compares as lit.
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_BORDER);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_BORDER);
    const float border[4] = {1, 1, 1, 1};
    glTexParameterfv(GL_TEXTURE_2D, GL_TEXTURE_BORDER_COLOR, border);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
    glGenFramebuffers(1, &shadow_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, shadow_fbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, shadow_tex, 0);
    glDrawBuffer(GL_NONE);
    glReadBuffer(GL_NONE);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw RuntimeFailure("render: the shadow map's framebuffer is incomplete");
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
  }

  // 4x MSAA when the GL has it (llvmpipe does); else none, and frames are drawn aliased.
  void make_msaa() {
    GLint max_samples = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    if (max_samples < 4) return;
    glGenRenderbuffers(1, &msaa_colour);
    glBindRenderbuffer(GL_RENDERBUFFER, msaa_colour);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_RGBA8, width, height);
    glGenRenderbuffers(1, &msaa_depth);
    glBindRenderbuffer(GL_RENDERBUFFER, msaa_depth);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_DEPTH_COMPONENT24, width, height);
    glGenFramebuffers(1, &msaa_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, msaa_fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, msaa_colour);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, msaa_depth);
    const bool ok = glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE;
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    if (!ok) {
      glDeleteFramebuffers(1, &msaa_fbo);
      glDeleteRenderbuffers(1, &msaa_colour);
      glDeleteRenderbuffers(1, &msaa_depth);
      msaa_fbo = msaa_colour = msaa_depth = 0;
      return;
    }
    samples = 4;
  }

  void draw_batches() {
    for (int p = 0; p < kProtoCount; ++p) {
      const auto& b = batch[p];
      if (b.empty()) continue;
      glBindVertexArray(vao[p]);
      glDrawElementsInstanced(GL_TRIANGLES, index_count[p], GL_UNSIGNED_INT, nullptr,
                              static_cast<GLsizei>(b.size()));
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

  m.program = link_program(kVertexShader, kFragmentShader);
  m.u_view_proj = glGetUniformLocation(m.program, "u_view_proj");
  m.u_light_view_proj = glGetUniformLocation(m.program, "u_light_view_proj");
  m.u_key_dir = glGetUniformLocation(m.program, "u_key_dir");
  m.u_eye = glGetUniformLocation(m.program, "u_eye");
  m.u_weights = glGetUniformLocation(m.program, "u_weights");
  m.u_view_dir = glGetUniformLocation(m.program, "u_view_dir");
  m.u_shadow = glGetUniformLocation(m.program, "u_shadow");
  m.u_shadow_map = glGetUniformLocation(m.program, "u_shadow_map");
  m.depth_program = link_program(kDepthVertexShader, kDepthFragmentShader);
  m.u_depth_light_view_proj = glGetUniformLocation(m.depth_program, "u_light_view_proj");

  glGenVertexArrays(kProtoCount, m.vao);
  glGenBuffers(kProtoCount, m.vbo);
  glGenBuffers(kProtoCount, m.ibo);
  glGenBuffers(kProtoCount, m.inst);
  m.upload(kBoxProto, box_mesh());
  m.upload(kSphereProto, sphere_mesh(16, 28));
  m.upload(kCylinderProto, cylinder_mesh(28));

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
    if (m.shadow_fbo) glDeleteFramebuffers(1, &m.shadow_fbo);
    if (m.shadow_tex) glDeleteTextures(1, &m.shadow_tex);
    if (m.msaa_fbo) glDeleteFramebuffers(1, &m.msaa_fbo);
    if (m.msaa_colour) glDeleteRenderbuffers(1, &m.msaa_colour);
    if (m.msaa_depth) glDeleteRenderbuffers(1, &m.msaa_depth);
    glDeleteBuffers(kProtoCount, m.inst);
    glDeleteBuffers(kProtoCount, m.ibo);
    glDeleteBuffers(kProtoCount, m.vbo);
    glDeleteVertexArrays(kProtoCount, m.vao);
    glDeleteProgram(m.program);
    glDeleteProgram(m.depth_program);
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
uint8_t* Renderer::mutable_rgba() {
  return impl_->frame.data();
}
const std::string& Renderer::gl_description() const {
  return impl_->description;
}
int Renderer::samples() const {
  return impl_->samples;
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
      case ShapeKind::kBox:
        for (int k = 0; k < 3; ++k) in.scale[k] = s.size[k];
        m.batch[kBoxProto].push_back(in);
        break;
      case ShapeKind::kSphere:
        in.scale[0] = in.scale[1] = in.scale[2] = s.size[0];
        m.batch[kSphereProto].push_back(in);
        break;
      case ShapeKind::kCylinder:
        in.scale[0] = in.scale[1] = s.size[0];
        in.scale[2] = s.size[2];
        m.batch[kCylinderProto].push_back(in);
        break;
      case ShapeKind::kCapsule: {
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

  // The shadow pass: an orthographic view along the key light over the shapes' bounds (shapes
  // larger than 4 m, a floor, receive shadows but do not widen the light's frustum).
  float light_vp[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  bool shadows = lighting.shadows && !shapes.empty();
  if (shadows) {
    Bounds b;
    for (const ShapeInstance& s : shapes) {
      if (std::max({s.size[0], s.size[1], s.size[2]}) > 2.0f) continue;
      Bounds one = bounds_of(std::span<const ShapeInstance>(&s, 1));
      for (int k = 0; k < 3; ++k) {
        b.lo[k] = b.empty ? one.lo[k] : std::min(b.lo[k], one.lo[k]);
        b.hi[k] = b.empty ? one.hi[k] : std::max(b.hi[k], one.hi[k]);
      }
      b.empty = false;
    }
    shadows = !b.empty;
    if (shadows) {
      float c[3], r2 = 0;
      for (int k = 0; k < 3; ++k) {
        c[k] = 0.5f * (b.lo[k] + b.hi[k]);
        r2 += 0.25f * (b.hi[k] - b.lo[k]) * (b.hi[k] - b.lo[k]);
      }
      const float r = std::max(0.05f, std::sqrt(r2));
      Camera lc;
      lc.projection = Camera::Projection::kOrthographic;
      for (int k = 0; k < 3; ++k) lc.target[k] = c[k], lc.eye[k] = c[k] + 2.0f * r * kd[k];
      lc.up[0] = 0, lc.up[1] = 0, lc.up[2] = 1;
      if (std::abs(kd[2]) > 0.99f) lc.up[1] = 1, lc.up[2] = 0;
      lc.ortho_half_width = lc.ortho_half_height = r;
      lc.near_plane = 0.0f;
      lc.far_plane = 4.0f * r;
      view_projection(lc, 1.0f, light_vp);
      if (!m.shadow_fbo) m.make_shadow_map();
      glBindFramebuffer(GL_FRAMEBUFFER, m.shadow_fbo);
      glViewport(0, 0, kShadowMapSize, kShadowMapSize);
      glClear(GL_DEPTH_BUFFER_BIT);
      glUseProgram(m.depth_program);
      glUniformMatrix4fv(m.u_depth_light_view_proj, 1, GL_FALSE, light_vp);
      // Front faces culled: the depth of the far side is stored, so lit faces do not shadow
      // themselves (acne) while thin shapes still cast.
      glCullFace(GL_FRONT);
      m.draw_batches();
      glCullFace(GL_BACK);
    }
  }

  const bool msaa = lighting.antialias;
  if (msaa && !m.msaa_fbo && m.samples == 0) {
    m.make_msaa();
    if (!m.samples) m.samples = -1;  // tried: none
  }
  const GLuint target = msaa && m.samples > 0 ? m.msaa_fbo : 0;
  glBindFramebuffer(GL_FRAMEBUFFER, target);
  glViewport(0, 0, m.width, m.height);
  glClearColor(m.background[0], m.background[1], m.background[2], 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glUseProgram(m.program);
  glUniformMatrix4fv(m.u_view_proj, 1, GL_FALSE, vp);
  glUniformMatrix4fv(m.u_light_view_proj, 1, GL_FALSE, light_vp);
  glUniform3fv(m.u_key_dir, 1, kd);
  glUniform3fv(m.u_eye, 1, camera.eye);
  glUniform3fv(m.u_view_dir, 1, view_dir);
  glUniform4f(m.u_weights, lighting.ambient, lighting.key, lighting.head,
              camera.projection == Camera::Projection::kOrthographic ? 1.0f : 0.0f);
  glUniform3f(m.u_shadow, shadows ? 1.0f : 0.0f, 1.0f / kShadowMapSize, lighting.specular);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, m.shadow_tex);
  glUniform1i(m.u_shadow_map, 0);
  m.draw_batches();
  if (target != 0) {
    glBindFramebuffer(GL_READ_FRAMEBUFFER, target);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    glBlitFramebuffer(0, 0, m.width, m.height, 0, 0, m.width, m.height, GL_COLOR_BUFFER_BIT,
                      GL_NEAREST);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
  }
  glFinish();  // OSMesa's frame buffer is complete only once GL has finished
  if (glGetError() != GL_NO_ERROR) throw RuntimeFailure("render: OpenGL reported an error");
}

}  // namespace ige::render
