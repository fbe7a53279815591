#include "systems/render/hud.hpp"

#include <ft2build.h>
#include FT_FREETYPE_H

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>

#include "engine/error.hpp"

namespace ige::render {
namespace {

constexpr const char* kFont = "/usr/share/fonts/truetype/dejavu/DejaVuSansMono-Bold.ttf";

struct Glyph {
  int width = 0, rows = 0, left = 0, top = 0, advance = 0;
  std::vector<uint8_t> alpha;  // rows top-down
};

}  // namespace

std::string hud_font_path() {
  std::error_code ec;
  if (!std::filesystem::exists(kFont, ec))
    throw RuntimeFailure(std::string("render: the HUD's font ") + kFont +
                         " is missing (Debian package fonts-dejavu-core; scripts/setup.sh installs "
                         "it), or give --hud false");
  return kFont;
}

struct HudPainter::Impl {
  int px = 12, line = 15, ascender = 11;
  std::array<Glyph, 128> glyphs;

  // Blends `rgb` with coverage `a` (0..255) times `opacity` into pixel (x, y), y from the top.
  static void blend(uint8_t* rgba, int w, int h, bool bottom_up, int x, int y, const uint8_t rgb[3],
                    float a) {
    if (x < 0 || y < 0 || x >= w || y >= h || a <= 0) return;
    uint8_t* p = rgba + (static_cast<size_t>(bottom_up ? h - 1 - y : y) * w + x) * 4;
    for (int k = 0; k < 3; ++k)
      p[k] = static_cast<uint8_t>(std::lround(p[k] + (rgb[k] - p[k]) * std::min(1.0f, a)));
  }
  static void rect(uint8_t* rgba, int w, int h, bool bottom_up, int x0, int y0, int x1, int y1,
                   const uint8_t rgb[3], float a) {
    for (int y = std::max(0, y0); y < std::min(h, y1); ++y)
      for (int x = std::max(0, x0); x < std::min(w, x1); ++x)
        blend(rgba, w, h, bottom_up, x, y, rgb, a);
  }
  int text_width(const std::string& s) const {
    int wsum = 0;
    for (unsigned char c : s) wsum += glyphs[c < 128 ? c : '?'].advance;
    return wsum;
  }
  // Text with its baseline at row `baseline`, starting at column x.
  void text(uint8_t* rgba, int w, int h, bool bottom_up, int x, int baseline, const std::string& s,
            const uint8_t rgb[3]) const {
    for (unsigned char c : s) {
      const Glyph& g = glyphs[c < 128 ? c : '?'];
      for (int r = 0; r < g.rows; ++r)
        for (int col = 0; col < g.width; ++col) {
          uint8_t cov = g.alpha[static_cast<size_t>(r) * g.width + col];
          if (cov)
            blend(rgba, w, h, bottom_up, x + g.left + col, baseline - g.top + r, rgb,
                  static_cast<float>(cov) / 255.0f);
        }
      x += g.advance;
    }
  }
};

HudPainter::HudPainter(int height) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.px = std::clamp(static_cast<int>(std::lround(height / 26.0)), 12, 64);
  FT_Library lib = nullptr;
  if (FT_Init_FreeType(&lib)) throw RuntimeFailure("render: FreeType could not start");
  FT_Face face = nullptr;
  const std::string font = hud_font_path();
  if (FT_New_Face(lib, font.c_str(), 0, &face)) {
    FT_Done_FreeType(lib);
    throw RuntimeFailure("render: FreeType cannot read the font " + font);
  }
  FT_Set_Pixel_Sizes(face, 0, static_cast<FT_UInt>(m.px));
  m.ascender = static_cast<int>(face->size->metrics.ascender >> 6);
  m.line = static_cast<int>(face->size->metrics.height >> 6);
  for (int c = 32; c < 127; ++c) {
    if (FT_Load_Char(face, static_cast<FT_ULong>(c), FT_LOAD_RENDER)) continue;
    const FT_GlyphSlot s = face->glyph;
    Glyph& g = m.glyphs[static_cast<size_t>(c)];
    g.width = static_cast<int>(s->bitmap.width);
    g.rows = static_cast<int>(s->bitmap.rows);
    g.left = s->bitmap_left;
    g.top = s->bitmap_top;
    g.advance = static_cast<int>(s->advance.x >> 6);
    g.alpha.resize(static_cast<size_t>(g.width) * g.rows);
    for (int r = 0; r < g.rows; ++r)
      std::copy(s->bitmap.buffer + r * s->bitmap.pitch,
                s->bitmap.buffer + r * s->bitmap.pitch + g.width,
                g.alpha.begin() + static_cast<long>(r) * g.width);
  }
  FT_Done_Face(face);
  FT_Done_FreeType(lib);
  for (auto& g : m.glyphs)
    if (g.advance == 0) g = m.glyphs['?'];
}

HudPainter::~HudPainter() = default;

int HudPainter::pixel_size() const {
  return impl_->px;
}
int HudPainter::line_height() const {
  return impl_->line;
}

void HudPainter::draw(uint8_t* rgba, int w, int h, bool bottom_up, const Hud& hud) const {
  const Impl& m = *impl_;
  const uint8_t white[3] = {255, 255, 255}, dark[3] = {12, 14, 18};
  const int pad = std::max(2, m.px / 4);
  if (!hud.lines.empty()) {
    int tw = 0;
    for (const auto& l : hud.lines) tw = std::max(tw, m.text_width(l));
    const int ph = static_cast<int>(hud.lines.size()) * m.line + 2 * pad;
    Impl::rect(rgba, w, h, bottom_up, 0, 0, tw + 2 * pad, ph, dark, 0.62f);
    for (size_t i = 0; i < hud.lines.size(); ++i)
      m.text(rgba, w, h, bottom_up, pad, pad + static_cast<int>(i) * m.line + m.ascender,
             hud.lines[i], white);
  }
  if (!hud.banner.empty()) {
    const int tw = m.text_width(hud.banner);
    uint8_t rgb[3];
    for (int k = 0; k < 3; ++k)
      rgb[k] = static_cast<uint8_t>(std::lround(255 * std::clamp(hud.banner_rgb[k], 0.0f, 1.0f)));
    const int x0 = w - tw - 3 * pad;
    Impl::rect(rgba, w, h, bottom_up, x0, 0, w, m.line + 2 * pad, rgb, 0.9f);
    m.text(rgba, w, h, bottom_up, x0 + pad + pad / 2, pad + m.ascender, hud.banner, white);
  }
  if (!hud.marks.empty()) {
    // Rows of marks along the bottom: a square (filled green when on, hollow grey when off) and
    // its label, left to right, wrapped to the frame's width.
    const int box = std::max(6, m.px * 3 / 4);
    std::vector<std::vector<size_t>> rows(1);
    int x_used = pad;
    for (size_t i = 0; i < hud.marks.size(); ++i) {
      const int wmark = box + pad + m.text_width(hud.marks[i].label) + 2 * pad;
      if (x_used + wmark > w && !rows.back().empty()) rows.emplace_back(), x_used = pad;
      rows.back().push_back(i);
      x_used += wmark;
    }
    const uint8_t on[3] = {60, 220, 90}, off[3] = {150, 150, 150};
    const int row_h = m.line + pad;
    const int y_top = h - static_cast<int>(rows.size()) * row_h - pad;
    for (size_t r = 0; r < rows.size(); ++r) {
      int total = pad;
      for (size_t i : rows[r]) total += box + pad + m.text_width(hud.marks[i].label) + 2 * pad;
      const int y0 = y_top + static_cast<int>(r) * row_h;
      Impl::rect(rgba, w, h, bottom_up, 0, r == 0 ? y0 : y0 + pad, std::min(w, total),
                 y0 + row_h + pad, dark, 0.62f);
      int x = pad;
      const int by0 = y0 + pad + (m.line - box) / 2;
      for (size_t i : rows[r]) {
        const HudMark& mk = hud.marks[i];
        const uint8_t* c = mk.on ? on : off;
        if (mk.on) {
          Impl::rect(rgba, w, h, bottom_up, x, by0, x + box, by0 + box, c, 1.0f);
        } else {
          const int t = std::max(1, box / 6);
          Impl::rect(rgba, w, h, bottom_up, x, by0, x + box, by0 + t, c, 1.0f);
          Impl::rect(rgba, w, h, bottom_up, x, by0 + box - t, x + box, by0 + box, c, 1.0f);
          Impl::rect(rgba, w, h, bottom_up, x, by0, x + t, by0 + box, c, 1.0f);
          Impl::rect(rgba, w, h, bottom_up, x + box - t, by0, x + box, by0 + box, c, 1.0f);
        }
        x += box + pad;
        m.text(rgba, w, h, bottom_up, x, y0 + pad + m.ascender, mk.label, mk.on ? white : off);
        x += m.text_width(mk.label) + 2 * pad;
      }
    }
  }
}

}  // namespace ige::render
