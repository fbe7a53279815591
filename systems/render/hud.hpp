#pragma once
/// A heads-up display drawn over a rendered frame: lines of text at the top left on a dark
/// translucent panel, an optional banner (e.g. "SUCCESS") at the top right, and a row of
/// labelled marks along the bottom (filled: on, hollow: off). Text is set with FreeType in
/// DejaVu Sans Mono Bold (Debian's fonts-dejavu-core), anti-aliased, at a pixel size that grows
/// with the frame's height (12 px at 240 rows and below, 18 px at 480), so a 320 x 240 frame stays
/// readable.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace ige::render {

struct HudMark {
  std::string label;
  bool on = false;
};

struct Hud {
  std::vector<std::string> lines;  ///< top left, one per line (ASCII)
  std::vector<HudMark> marks;      ///< a row along the bottom
  std::string banner;              ///< top right, when not empty
  float banner_rgb[3] = {0.15f, 0.65f, 0.25f};
};

/// The font file the HUD uses (throws RuntimeFailure naming the Debian package when missing).
std::string hud_font_path();

class HudPainter {
 public:
  /// For frames `height` rows high. Throws RuntimeFailure when FreeType or the font fails.
  explicit HudPainter(int height);
  ~HudPainter();
  HudPainter(const HudPainter&) = delete;
  HudPainter& operator=(const HudPainter&) = delete;

  /// Draws `hud` into `rgba` (RGBA8, width x height, rows bottom-up when `bottom_up`).
  void draw(uint8_t* rgba, int width, int height, bool bottom_up, const Hud& hud) const;
  /// The font's pixel size and line height in pixels.
  int pixel_size() const;
  int line_height() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ige::render
