#pragma once
/// PNG files by libpng. A frame is written to a temporary name beside its target and renamed into
/// place once complete, so a crash or a full disk never leaves a half-written PNG under the final
/// name.
#include <cstdint>
#include <string>
#include <vector>

namespace ige::render {

struct PngOptions {
  /// zlib level 0 (store) .. 9 (smallest). 1 is the default: rendered frames are mostly flat
  /// colour, so the fastest level already shrinks them well (see bench/README.md, Rendering).
  int compression_level = 1;
  /// libpng row filters: "none", "sub", "up", "paeth" or "all" (libpng's adaptive choice). "none"
  /// is the default: on flat-shaded frames at level 1 it gives files within 1 % of "sub" and
  /// encodes about 25 % faster (bench/README.md, Rendering).
  std::string filter = "none";
};

/// Throws UsageError naming --png-level / --png-filter for values outside the lists above.
void check_png_options(const PngOptions& o);

/// Writes `rgba` (RGBA8, `width` x `height`, rows top-down, or bottom-up when `bottom_up`) as an
/// RGB PNG at `path` (alpha dropped: frames are opaque). Throws RuntimeFailure with the path and
/// the reason on any failure, leaving neither `path` nor the temporary file behind.
void write_png(const std::string& path, const uint8_t* rgba, int width, int height, bool bottom_up,
               const PngOptions& options = {});

/// Reads an 8-bit RGB or RGBA PNG into RGB8 rows top-down (for tests and checks); throws
/// RuntimeFailure if the file is missing or not such a PNG.
void read_png_rgb(const std::string& path, std::vector<uint8_t>& rgb, int& width, int& height);

}  // namespace ige::render
