#pragma once
/// Video files of rendered frames, streamed frame by frame to the encoder (no PNGs in between):
///  - `.mp4`: H.264 through Debian's libavcodec (its libx264 encoder; without it the best H.264
///    encoder the library has, else MPEG-4 part 2), 4:2:0, muxed by libavformat;
///  - `.gif`: giflib, each frame with its own 256-colour palette (median cut of the frame's
///    colours), looping, the frame delays in centiseconds rounded so the timeline keeps the rate.
/// A video is written to a temporary name beside its target and renamed into place by finish();
/// a writer destroyed before finish() (an exception, Ctrl-C) removes the temporary file, so a
/// file under the final name is always whole.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace ige::render {

enum class VideoFormat { kMp4, kGif };

/// The format of `path` by its extension (case-insensitive), or a UsageError naming `flag` for
/// any other extension.
VideoFormat video_format(const std::string& path, const std::string& flag = "--video");

/// Throws UsageError naming `flag` / --fps / --width / --height when `path`'s format cannot hold
/// such frames: an unknown extension, fps outside (0, 240] (a GIF: (0, 50], its delays are
/// centiseconds and players clamp shorter ones), an odd width or height for MP4 (4:2:0), or a
/// folder that does not exist or cannot be written.
void check_video(const std::string& path, int width, int height, double fps,
                 const std::string& flag = "--video");

class VideoWriter {
 public:
  /// Opens the temporary file and the encoder; see check_video for what throws UsageError, and
  /// RuntimeFailure for an encoder or file failure.
  VideoWriter(const std::string& path, int width, int height, double fps,
              const std::string& flag = "--video");
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  /// Appends one RGBA8 frame of the writer's size (rows top-down, or bottom-up when `bottom_up`).
  void add(const uint8_t* rgba, bool bottom_up);
  /// Flushes the encoder, closes the file and renames it into place. Throws RuntimeFailure on a
  /// failure (and removes the temporary file); a second call does nothing.
  void finish();

  int frames() const;
  /// The encoder used: "libx264", "mpeg4", "giflib" ...
  const std::string& encoder() const;
  const std::string& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A video as libavformat / libavcodec decode it (tests and checks; reads MP4 and GIF alike).
struct DecodedVideo {
  int width = 0, height = 0;
  int frames = 0;            ///< frames decoded
  double fps = 0;            ///< the stream's average frame rate (0 when it records none)
  std::string codec;         ///< the decoder's name: "h264", "gif", ...
  std::vector<uint8_t> rgb;  ///< with keep_frames: every frame as RGB8 rows top-down, in order
};

/// Decodes every frame of `path`; throws RuntimeFailure when it cannot be opened or decoded.
DecodedVideo read_video(const std::string& path, bool keep_frames = false);

}  // namespace ige::render
