#include "systems/render/video.hpp"

#include <fcntl.h>
#include <gif_lib.h>
#include <unistd.h>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "engine/error.hpp"

namespace ige::render {
namespace fs = std::filesystem;
namespace {

std::string av_error(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// --- GIF: a palette per frame by median cut over a 5-bit-per-channel histogram ---------------

struct Box {
  int lo[3], hi[3];  // inclusive bin ranges per channel (0..31)
  int64_t count;
};

class Quantizer {
 public:
  // Fills `palette` (256 RGB) and `index` (one byte per pixel) for an RGBA frame, rows top-down.
  void run(const uint8_t* rgba, int width, int height, bool bottom_up, GifColorType* palette,
           std::vector<GifPixelType>& index) {
    std::fill(hist_.begin(), hist_.end(), 0);
    const size_t n = static_cast<size_t>(width) * static_cast<size_t>(height);
    bins_.resize(n);
    for (int y = 0; y < height; ++y) {
      const uint8_t* row = rgba + static_cast<size_t>(bottom_up ? height - 1 - y : y) *
                                      static_cast<size_t>(width) * 4;
      for (int x = 0; x < width; ++x) {
        const uint8_t* p = row + static_cast<size_t>(x) * 4;
        uint16_t b = static_cast<uint16_t>(((p[0] >> 3) << 10) | ((p[1] >> 3) << 5) | (p[2] >> 3));
        bins_[static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)] = b;
        ++hist_[b];
      }
    }
    std::vector<Box> boxes;
    boxes.push_back(shrink(Box{{0, 0, 0}, {31, 31, 31}, 0}));
    while (boxes.size() < 256) {
      // Split the box with the most pixels times its longest side, at its median along it.
      int best = -1;
      int64_t best_score = 0;
      for (size_t i = 0; i < boxes.size(); ++i) {
        const Box& b = boxes[i];
        int side = 0;
        for (int c = 0; c < 3; ++c) side = std::max(side, b.hi[c] - b.lo[c]);
        int64_t score = side > 0 ? b.count * side : 0;
        if (score > best_score) best_score = score, best = static_cast<int>(i);
      }
      if (best < 0) break;
      Box b = boxes[static_cast<size_t>(best)];
      int axis = 0;
      for (int c = 1; c < 3; ++c)
        if (b.hi[c] - b.lo[c] > b.hi[axis] - b.lo[axis]) axis = c;
      std::array<int64_t, 32> along{};
      for_each_bin(b, [&](int r, int g, int bl, int64_t cnt) {
        const int v[3] = {r, g, bl};
        along[static_cast<size_t>(v[axis])] += cnt;
      });
      int64_t acc = 0;
      int cut = b.lo[axis];
      for (int v = b.lo[axis]; v < b.hi[axis]; ++v) {
        acc += along[static_cast<size_t>(v)];
        cut = v;
        if (2 * acc >= b.count) break;
      }
      Box a = b, c = b;
      a.hi[axis] = cut;
      c.lo[axis] = cut + 1;
      boxes[static_cast<size_t>(best)] = shrink(a);
      boxes.push_back(shrink(c));
    }
    // Each box's colour: the count-weighted mean of its bins (bin centres).
    for (size_t i = 0; i < 256; ++i) palette[i] = GifColorType{0, 0, 0};
    for (size_t i = 0; i < boxes.size(); ++i) {
      double s[3] = {0, 0, 0};
      int64_t total = 0;
      for_each_bin(boxes[i], [&](int r, int g, int bl, int64_t cnt) {
        s[0] += cnt * (r * 8 + 4), s[1] += cnt * (g * 8 + 4), s[2] += cnt * (bl * 8 + 4);
        total += cnt;
      });
      if (total == 0) continue;
      palette[i] = GifColorType{static_cast<GifByteType>(std::min(255.0, s[0] / total + 0.5)),
                                static_cast<GifByteType>(std::min(255.0, s[1] / total + 0.5)),
                                static_cast<GifByteType>(std::min(255.0, s[2] / total + 0.5))};
    }
    // Every occupied bin maps to its nearest palette colour.
    const int used = static_cast<int>(boxes.size());
    for (size_t b = 0; b < hist_.size(); ++b) {
      if (!hist_[b]) continue;
      int r = static_cast<int>(b >> 10) * 8 + 4, g = static_cast<int>((b >> 5) & 31) * 8 + 4,
          bl = static_cast<int>(b & 31) * 8 + 4;
      int best = 0, best_d = 1 << 30;
      for (int i = 0; i < used; ++i) {
        int dr = r - palette[i].Red, dg = g - palette[i].Green, db = bl - palette[i].Blue;
        int d = 3 * dr * dr + 4 * dg * dg + 2 * db * db;
        if (d < best_d) best_d = d, best = i;
      }
      map_[b] = static_cast<uint8_t>(best);
    }
    index.resize(n);
    for (size_t i = 0; i < n; ++i) index[i] = map_[bins_[i]];
  }

 private:
  template <class F>
  void for_each_bin(const Box& b, F&& f) const {
    for (int r = b.lo[0]; r <= b.hi[0]; ++r)
      for (int g = b.lo[1]; g <= b.hi[1]; ++g)
        for (int bl = b.lo[2]; bl <= b.hi[2]; ++bl) {
          int64_t cnt = hist_[static_cast<size_t>((r << 10) | (g << 5) | bl)];
          if (cnt) f(r, g, bl, cnt);
        }
  }
  // The box cut down to the bins it holds, with their count.
  Box shrink(Box b) const {
    Box out{{31, 31, 31}, {0, 0, 0}, 0};
    for_each_bin(b, [&](int r, int g, int bl, int64_t cnt) {
      const int v[3] = {r, g, bl};
      for (int c = 0; c < 3; ++c)
        out.lo[c] = std::min(out.lo[c], v[c]), out.hi[c] = std::max(out.hi[c], v[c]);
      out.count += cnt;
    });
    if (out.count == 0) return Box{{b.lo[0], b.lo[1], b.lo[2]}, {b.lo[0], b.lo[1], b.lo[2]}, 0};
    return out;
  }

  std::array<int64_t, 32768> hist_{};
  std::array<uint8_t, 32768> map_{};
  std::vector<uint16_t> bins_;
};

}  // namespace

VideoFormat video_format(const std::string& path, const std::string& flag) {
  const std::string e = lower_ext(path);
  if (e == ".mp4") return VideoFormat::kMp4;
  if (e == ".gif") return VideoFormat::kGif;
  throw UsageError(flag + " " + path + ": unknown video type '" + e +
                   "'; give a file name ending in .mp4 (H.264) or .gif");
}

void check_video(const std::string& path, int width, int height, double fps,
                 const std::string& flag) {
  const VideoFormat f = video_format(path, flag);
  if (!(fps > 0) || fps > 240)
    throw UsageError("--fps must be above 0 and at most 240, got " + std::to_string(fps));
  if (f == VideoFormat::kGif && fps > 50)
    throw UsageError("--fps: a GIF plays at most 50 frames/s (its delays are centiseconds), got " +
                     std::to_string(fps) + "; lower --fps or write .mp4");
  if (f == VideoFormat::kMp4 && (width % 2 || height % 2))
    throw UsageError(
        "--width / --height: an MP4 (H.264, 4:2:0) needs an even width and height, got " +
        std::to_string(width) + "x" + std::to_string(height));
  fs::path dir = fs::absolute(fs::path(path)).parent_path();
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw UsageError(flag + " " + path + ": folder '" + dir.string() + "' does not exist");
  if (::access(dir.c_str(), W_OK) != 0)
    throw UsageError(flag + " " + path + ": folder '" + dir.string() + "' is not writable");
  if (fs::is_directory(path, ec))
    throw UsageError(flag + " " + path + ": is a folder; give a file name");
}

struct VideoWriter::Impl {
  std::string path, tmp, encoder;
  VideoFormat format = VideoFormat::kMp4;
  int width = 0, height = 0, frames = 0;
  double fps = 0;
  bool finished = false;
  // MP4
  AVFormatContext* fmt = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  bool header_written = false;
  // GIF
  GifFileType* gif = nullptr;
  Quantizer quantizer;
  std::vector<GifPixelType> index;
  int64_t gif_centis = 0;  // the timeline so far, centiseconds

  void release() {
    if (sws) sws_freeContext(sws), sws = nullptr;
    if (packet) av_packet_free(&packet);
    if (frame) av_frame_free(&frame);
    if (codec) avcodec_free_context(&codec);
    if (fmt) {
      if (fmt->pb) avio_closep(&fmt->pb);
      avformat_free_context(fmt);
      fmt = nullptr;
    }
    if (gif) {
      int err = 0;
      EGifCloseFile(gif, &err);
      gif = nullptr;
    }
  }

  void fail(const std::string& what) {
    release();
    std::error_code ec;
    fs::remove(tmp, ec);
    throw RuntimeFailure("video " + path + ": " + what);
  }

  // Sends `f` (null: flush) and writes every packet the encoder gives back.
  void encode(AVFrame* f) {
    int rc = avcodec_send_frame(codec, f);
    if (rc < 0) fail("encoding failed: " + av_error(rc));
    for (;;) {
      rc = avcodec_receive_packet(codec, packet);
      if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) return;
      if (rc < 0) fail("encoding failed: " + av_error(rc));
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      rc = av_interleaved_write_frame(fmt, packet);
      if (rc < 0) fail("writing failed: " + av_error(rc));
    }
  }

  void open_mp4() {
    int rc = avformat_alloc_output_context2(&fmt, nullptr, "mp4", tmp.c_str());
    if (rc < 0 || !fmt) fail("no mp4 muxer: " + av_error(rc));
    const AVCodec* c = avcodec_find_encoder_by_name("libx264");
    if (!c) c = avcodec_find_encoder(AV_CODEC_ID_H264);
    if (!c) c = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
    if (!c) fail("libavcodec has neither an H.264 nor an MPEG-4 encoder");
    encoder = c->name;
    stream = avformat_new_stream(fmt, nullptr);
    codec = avcodec_alloc_context3(c);
    if (!stream || !codec) fail("out of memory");
    const AVRational rate = av_d2q(fps, 100000);
    codec->width = width;
    codec->height = height;
    codec->time_base = av_inv_q(rate);
    codec->framerate = rate;
    codec->pix_fmt = AV_PIX_FMT_YUV420P;
    codec->gop_size = std::max(1, static_cast<int>(std::lround(fps * 2)));
    codec->color_range = AVCOL_RANGE_MPEG;
    codec->colorspace = AVCOL_SPC_SMPTE170M;
    codec->color_primaries = AVCOL_PRI_SMPTE170M;
    codec->color_trc = AVCOL_TRC_SMPTE170M;
    if (fmt->oformat->flags & AVFMT_GLOBALHEADER) codec->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    AVDictionary* opts = nullptr;
    if (encoder == "libx264") {
      // Rendered frames are flat colour with sharp edges: crf 20 keeps the HUD's text crisp at a
      // few tens of kB per second; veryfast keeps encoding well ahead of rendering.
      av_dict_set(&opts, "preset", "veryfast", 0);
      av_dict_set(&opts, "crf", "20", 0);
    } else {
      codec->bit_rate = static_cast<int64_t>(width) * height * 4;
    }
    rc = avcodec_open2(codec, c, &opts);
    av_dict_free(&opts);
    if (rc < 0) fail("cannot open encoder " + encoder + ": " + av_error(rc));
    rc = avcodec_parameters_from_context(stream->codecpar, codec);
    if (rc < 0) fail(av_error(rc));
    stream->time_base = codec->time_base;
    stream->avg_frame_rate = rate;
    rc = avio_open(&fmt->pb, tmp.c_str(), AVIO_FLAG_WRITE);
    if (rc < 0) fail("cannot open " + tmp + ": " + av_error(rc));
    rc = avformat_write_header(fmt, nullptr);
    if (rc < 0) fail("cannot write the header: " + av_error(rc));
    header_written = true;
    frame = av_frame_alloc();
    packet = av_packet_alloc();
    if (!frame || !packet) fail("out of memory");
    frame->format = AV_PIX_FMT_YUV420P;
    frame->width = width;
    frame->height = height;
    rc = av_frame_get_buffer(frame, 0);
    if (rc < 0) fail(av_error(rc));
    sws = sws_getContext(width, height, AV_PIX_FMT_RGBA, width, height, AV_PIX_FMT_YUV420P,
                         SWS_BILINEAR, nullptr, nullptr, nullptr);
    if (!sws) fail("no RGBA to YUV 4:2:0 converter");
  }

  void open_gif() {
    int err = 0;
    // Opened here, not by EGifOpenFileName (which makes the file 0600): 0666 under the umask,
    // as every other file the program writes.
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0666);
    if (fd < 0) fail(std::string("cannot open: ") + std::strerror(errno));
    gif = EGifOpenFileHandle(fd, &err);
    if (!gif) ::close(fd);
    if (!gif) fail(std::string("cannot open: ") + GifErrorString(err));
    EGifSetGifVersion(gif, true);
    if (EGifPutScreenDesc(gif, width, height, 8, 0, nullptr) == GIF_ERROR)
      fail(GifErrorString(gif->Error));
    // Loop forever (the Netscape application extension).
    const GifByteType loop[3] = {1, 0, 0};
    if (EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE) == GIF_ERROR ||
        EGifPutExtensionBlock(gif, 11, "NETSCAPE2.0") == GIF_ERROR ||
        EGifPutExtensionBlock(gif, 3, loop) == GIF_ERROR ||
        EGifPutExtensionTrailer(gif) == GIF_ERROR)
      fail(GifErrorString(gif->Error));
    encoder = "giflib";
  }
};

VideoWriter::VideoWriter(const std::string& path, int width, int height, double fps,
                         const std::string& flag)
    : impl_(std::make_unique<Impl>()) {
  check_video(path, width, height, fps, flag);
  av_log_set_level(AV_LOG_ERROR);  // libx264's statistics are not ours to print
  Impl& m = *impl_;
  m.path = path;
  m.format = video_format(path, flag);
  m.width = width;
  m.height = height;
  m.fps = fps;
  fs::path p(path);
  // snprintf, not string concatenation: GCC 12 warns -Wrestrict on that (GCC bug 105329).
  char tail[48];
  std::snprintf(tail, sizeof tail, ".part%ld", static_cast<long>(::getpid()));
  std::string name(".");
  name.append(p.filename().string()).append(tail);
  m.tmp = (p.parent_path() / name).string();
  if (m.format == VideoFormat::kMp4)
    m.open_mp4();
  else
    m.open_gif();
}

VideoWriter::~VideoWriter() {
  if (!impl_ || impl_->finished) return;
  impl_->release();
  std::error_code ec;
  fs::remove(impl_->tmp, ec);
}

void VideoWriter::add(const uint8_t* rgba, bool bottom_up) {
  Impl& m = *impl_;
  IGE_ASSERT(!m.finished, "VideoWriter::add after finish");
  if (m.format == VideoFormat::kMp4) {
    int rc = av_frame_make_writable(m.frame);
    if (rc < 0) m.fail(av_error(rc));
    const int stride = m.width * 4;
    const uint8_t* src[1] = {bottom_up ? rgba + static_cast<size_t>(m.height - 1) * stride : rgba};
    const int src_stride[1] = {bottom_up ? -stride : stride};
    sws_scale(m.sws, src, src_stride, 0, m.height, m.frame->data, m.frame->linesize);
    m.frame->pts = m.frames;
    m.encode(m.frame);
  } else {
    GifColorType colours[256];
    m.quantizer.run(rgba, m.width, m.height, bottom_up, colours, m.index);
    // The delay that keeps frame k + 1 at (k + 1) / fps seconds on a centisecond clock.
    const int64_t next = std::llround(100.0 * (m.frames + 1) / m.fps);
    const int delay = static_cast<int>(std::max<int64_t>(2, next - m.gif_centis));
    m.gif_centis += delay;
    GraphicsControlBlock gcb{};
    gcb.DisposalMode = DISPOSE_DO_NOT;
    gcb.UserInputFlag = false;
    gcb.DelayTime = delay;
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    size_t len = EGifGCBToExtension(&gcb, ext);
    ColorMapObject* map = GifMakeMapObject(256, colours);
    if (!map) m.fail("out of memory");
    bool ok =
        EGifPutExtension(m.gif, GRAPHICS_EXT_FUNC_CODE, static_cast<int>(len), ext) != GIF_ERROR &&
        EGifPutImageDesc(m.gif, 0, 0, m.width, m.height, false, map) != GIF_ERROR;
    GifFreeMapObject(map);
    for (int y = 0; ok && y < m.height; ++y)
      ok = EGifPutLine(m.gif, m.index.data() + static_cast<size_t>(y) * m.width, m.width) !=
           GIF_ERROR;
    if (!ok) m.fail(std::string("writing failed: ") + GifErrorString(m.gif->Error));
  }
  ++m.frames;
}

void VideoWriter::finish() {
  Impl& m = *impl_;
  if (m.finished) return;
  if (m.format == VideoFormat::kMp4) {
    m.encode(nullptr);
    int rc = av_write_trailer(m.fmt);
    if (rc < 0) m.fail("cannot write the trailer: " + av_error(rc));
    rc = avio_closep(&m.fmt->pb);
    if (rc < 0) m.fail("cannot close: " + av_error(rc));
  } else {
    int err = 0;
    int rc = EGifCloseFile(m.gif, &err);
    m.gif = nullptr;
    if (rc == GIF_ERROR) m.fail(std::string("cannot close: ") + GifErrorString(err));
  }
  m.release();
  std::error_code ec;
  fs::rename(m.tmp, m.path, ec);
  if (ec) {
    fs::remove(m.tmp, ec);
    throw RuntimeFailure("video " + m.path + ": cannot rename it into place: " + ec.message());
  }
  m.finished = true;
}

int VideoWriter::frames() const {
  return impl_->frames;
}
const std::string& VideoWriter::encoder() const {
  return impl_->encoder;
}
const std::string& VideoWriter::path() const {
  return impl_->path;
}

DecodedVideo read_video(const std::string& path, bool keep_frames) {
  DecodedVideo out;
  av_log_set_level(AV_LOG_ERROR);
  AVFormatContext* fmt = nullptr;
  int rc = avformat_open_input(&fmt, path.c_str(), nullptr, nullptr);
  if (rc < 0) throw RuntimeFailure("video " + path + ": cannot open: " + av_error(rc));
  AVCodecContext* dec = nullptr;
  AVFrame* frame = av_frame_alloc();
  AVPacket* packet = av_packet_alloc();
  SwsContext* sws = nullptr;
  std::string error;
  auto drain = [&]() -> bool {
    for (;;) {
      int r = avcodec_receive_frame(dec, frame);
      if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return true;
      if (r < 0) {
        error = "decoding failed: " + av_error(r);
        return false;
      }
      ++out.frames;
      if (keep_frames) {
        sws = sws_getCachedContext(sws, frame->width, frame->height,
                                   static_cast<AVPixelFormat>(frame->format), out.width, out.height,
                                   AV_PIX_FMT_RGB24, SWS_POINT, nullptr, nullptr, nullptr);
        const size_t bytes = static_cast<size_t>(out.width) * out.height * 3;
        size_t at = out.rgb.size();
        out.rgb.resize(at + bytes);
        uint8_t* dst[1] = {out.rgb.data() + at};
        int dst_stride[1] = {out.width * 3};
        sws_scale(sws, frame->data, frame->linesize, 0, frame->height, dst, dst_stride);
      }
    }
  };
  do {
    rc = avformat_find_stream_info(fmt, nullptr);
    if (rc < 0) {
      error = "no stream info: " + av_error(rc);
      break;
    }
    const AVCodec* codec = nullptr;
    int s = av_find_best_stream(fmt, AVMEDIA_TYPE_VIDEO, -1, -1, &codec, 0);
    if (s < 0 || !codec) {
      error = "no video stream";
      break;
    }
    AVStream* st = fmt->streams[s];
    dec = avcodec_alloc_context3(codec);
    avcodec_parameters_to_context(dec, st->codecpar);
    dec->thread_count = 1;
    if ((rc = avcodec_open2(dec, codec, nullptr)) < 0) {
      error = "cannot open decoder: " + av_error(rc);
      break;
    }
    out.codec = codec->name;
    out.width = st->codecpar->width;
    out.height = st->codecpar->height;
    if (st->avg_frame_rate.den > 0) out.fps = av_q2d(st->avg_frame_rate);
    bool ok = true;
    while (ok && av_read_frame(fmt, packet) >= 0) {
      if (packet->stream_index == s) {
        rc = avcodec_send_packet(dec, packet);
        if (rc < 0) error = "decoding failed: " + av_error(rc), ok = false;
        if (ok) ok = drain();
      }
      av_packet_unref(packet);
    }
    if (ok) {
      avcodec_send_packet(dec, nullptr);
      drain();
    }
  } while (false);
  if (sws) sws_freeContext(sws);
  av_packet_free(&packet);
  av_frame_free(&frame);
  if (dec) avcodec_free_context(&dec);
  avformat_close_input(&fmt);
  if (!error.empty()) throw RuntimeFailure("video " + path + ": " + error);
  return out;
}

}  // namespace ige::render
