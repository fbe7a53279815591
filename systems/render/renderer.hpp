#pragma once
/// Offscreen frames of a scene's shapes with OSMesa (Mesa's off-screen OpenGL; llvmpipe, so no
/// display and no GPU are needed, as on CI). One GL context per Renderer, made once and reused for
/// every frame; the prototype meshes (engine/shape_mesh.hpp's box, sphere and cylinder; a capsule
/// is a cylinder plus two spheres) are uploaded once, and each frame draws every shape of a kind in
/// one instanced call with per-shape position, orientation, scale and colour. Lighting is per
/// pixel, with the key light's shadows from a 1024 x 1024 shadow map, and 3-D frames are
/// anti-aliased with 4x MSAA (a multisampled framebuffer resolved into OSMesa's buffer) when the GL
/// offers it (Lighting).
///
/// Not thread-safe: OSMesa binds a context to the calling thread, so draw from one thread.
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "engine/geometry.hpp"
#include "systems/render/view.hpp"

namespace ige::render {

inline constexpr int kMaxFrameSize = 8192;

/// Throws UsageError naming --width / --height unless 1 <= width, height <= kMaxFrameSize.
void check_frame_size(int width, int height);

class Renderer {
 public:
  /// A `width` x `height` RGBA frame. Throws UsageError for a bad size (see check_frame_size) and
  /// RuntimeFailure when OSMesa cannot make a context.
  Renderer(int width, int height);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Draws `shapes` seen by `camera` over the background colour; the frame is complete (GL
  /// finished) when this returns.
  void draw(std::span<const ShapeInstance> shapes, const Camera& camera,
            const Lighting& lighting = {});

  void set_background(float r, float g, float b);
  int width() const;
  int height() const;
  /// The frame, RGBA8, rows bottom-up (OpenGL's order): row 0 is the image's bottom row.
  const uint8_t* rgba() const;
  /// The same frame, writable (a HUD drawn over it); the next draw() overwrites it.
  uint8_t* mutable_rgba();
  /// MSAA samples per pixel used for anti-aliased frames: 4, or -1 when the GL has none, 0 before
  /// the first anti-aliased frame.
  int samples() const;
  /// The pixel at column x (0 = left), row y (0 = top), as RGB.
  std::array<uint8_t, 3> pixel(int x, int y) const;
  /// What OSMesa gave, e.g. "4.5 (Core Profile) Mesa 22.3.6, llvmpipe (LLVM 15.0.6, 256 bits)".
  const std::string& gl_description() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ige::render
