#include "systems/render/png_writer.hpp"

#include <png.h>
#include <unistd.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <vector>

#include "engine/error.hpp"

namespace ige::render {
namespace {

int filter_flags(const std::string& f) {
  if (f == "none") return PNG_FILTER_NONE;
  if (f == "sub") return PNG_FILTER_SUB;
  if (f == "up") return PNG_FILTER_UP;
  if (f == "paeth") return PNG_FILTER_PAETH;
  if (f == "all") return PNG_ALL_FILTERS;
  return -1;
}

// libpng reports errors by longjmp. Everything this function touches across setjmp is either a
// parameter, volatile, or owned by libpng, so no C++ destructor is skipped. Returns an empty string
// on success, else libpng's message.
void on_png_error(png_structp png, png_const_charp msg) {
  auto* out = static_cast<char*>(png_get_error_ptr(png));
  std::snprintf(out, 256, "%s", msg);
  png_longjmp(png, 1);
}
void on_png_warning(png_structp, png_const_charp) {}

bool encode(FILE* fp, const uint8_t* rgba, int width, int height, bool bottom_up, int level,
            int filters, png_bytep* rows, char* err) {
  png_structp png =
      png_create_write_struct(PNG_LIBPNG_VER_STRING, err, on_png_error, on_png_warning);
  if (!png) {
    std::snprintf(err, 256, "out of memory");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_init_io(png, fp);
  png_set_compression_level(png, level);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, filters);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_set_filler(png, 0, PNG_FILLER_AFTER);  // the input has a 4th byte per pixel: skip it
  const size_t stride = static_cast<size_t>(width) * 4;
  for (int y = 0; y < height; ++y) {
    int src = bottom_up ? height - 1 - y : y;
    rows[y] = const_cast<png_bytep>(rgba + static_cast<size_t>(src) * stride);
  }
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

void check_png_options(const PngOptions& o) {
  if (o.compression_level < 0 || o.compression_level > 9)
    throw UsageError("--png-level must be 0 to 9, got " + std::to_string(o.compression_level));
  if (filter_flags(o.filter) < 0)
    throw UsageError("--png-filter: unknown filter '" + o.filter +
                     "'; allowed: none, sub, up, paeth, all");
}

void write_png(const std::string& path, const uint8_t* rgba, int width, int height, bool bottom_up,
               const PngOptions& options) {
  check_png_options(options);
  // The temporary name is unique per process, so two writers of one folder cannot collide.
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  FILE* fp = std::fopen(tmp.c_str(), "wb");
  if (!fp) throw RuntimeFailure("cannot write '" + path + "': " + std::strerror(errno));
  std::vector<png_bytep> rows(static_cast<size_t>(height));
  char err[256] = {};
  bool ok = encode(fp, rgba, width, height, bottom_up, options.compression_level,
                   filter_flags(options.filter), rows.data(), err);
  // fclose flushes: a full disk shows up here, so it decides success as much as encode() does.
  if (std::fclose(fp) != 0 && ok) {
    ok = false;
    std::snprintf(err, sizeof err, "%s", std::strerror(errno));
  }
  if (ok && std::rename(tmp.c_str(), path.c_str()) != 0) {
    ok = false;
    std::snprintf(err, sizeof err, "rename failed: %s", std::strerror(errno));
  }
  if (!ok) {
    std::remove(tmp.c_str());
    throw RuntimeFailure("cannot write '" + path + "': " + err);
  }
}

void read_png_rgb(const std::string& path, std::vector<uint8_t>& rgb, int& width, int& height) {
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str()))
    throw RuntimeFailure("cannot read PNG '" + path + "': " + img.message);
  img.format = PNG_FORMAT_RGB;
  rgb.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, rgb.data(), 0, nullptr)) {
    std::string msg = img.message;
    png_image_free(&img);
    throw RuntimeFailure("cannot read PNG '" + path + "': " + msg);
  }
  width = static_cast<int>(img.width);
  height = static_cast<int>(img.height);
}

}  // namespace ige::render
