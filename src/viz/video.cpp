// MP4 through libavformat: H.264 (libx264) when this libavcodec has it,
// MPEG-4 part 2 otherwise (CLAP_VIDEO_CODEC = libx264 | mpeg4 forces one); RGB24 -> yuv420p by swscale. yuv420p halves the
// chroma resolution, so odd sizes are padded by one row/column (edge pixels
// repeated). The file is written beside its final name and renamed by
// close(), so a crash never leaves a truncated MP4 under the real name.
extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "clap/viz/image_io.h"
#include "internal.h"

namespace clap::viz {
namespace {

std::string av_error(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

}  // namespace

struct VideoWriter::Impl {
  std::filesystem::path path, tmp_path;
  int width = 0, height = 0;          // of the frames the caller writes
  int coded_width = 0, coded_height = 0;  // even
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  std::vector<std::uint8_t> padded;   // RGB24 at the coded size
  int frames = 0;
  bool open = false;

  [[noreturn]] void fail(const std::string& what, int code) const {
    throw std::runtime_error("VideoWriter " + path.string() + ": " + what +
                             (code < 0 ? " (" + av_error(code) + ")" : ""));
  }

  // Sends `f` (nullptr flushes) and writes every packet the encoder returns.
  void encode(AVFrame* f) {
    int rc = avcodec_send_frame(codec, f);
    if (rc < 0) fail("avcodec_send_frame", rc);
    while (true) {
      rc = avcodec_receive_packet(codec, packet);
      if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) return;
      if (rc < 0) fail("avcodec_receive_packet", rc);
      // Each frame lasts one period; without it the MP4's last sample gets no
      // duration and the edit list cuts that frame off on playback.
      packet->duration = 1;
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      rc = av_interleaved_write_frame(format, packet);  // takes the packet's data
      if (rc < 0) fail("av_interleaved_write_frame", rc);
    }
  }

  void release() {
    sws_freeContext(sws);
    sws = nullptr;
    av_frame_free(&frame);
    av_packet_free(&packet);
    avcodec_free_context(&codec);
    if (format) {
      if (format->pb) avio_closep(&format->pb);
      avformat_free_context(format);
      format = nullptr;
    }
  }
};

VideoWriter::VideoWriter(const std::filesystem::path& path, int width, int height, int fps)
    : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.path = path;
  s.tmp_path = path;
  s.tmp_path += ".partial";
  if (width <= 0 || height <= 0 || width > 8192 || height > 8192) {
    throw std::invalid_argument("VideoWriter " + path.string() + ": frame size " +
                                std::to_string(width) + "x" + std::to_string(height) +
                                " outside 1..8192");
  }
  if (fps <= 0 || fps > 1000) {
    throw std::invalid_argument("VideoWriter " + path.string() + ": fps " + std::to_string(fps) +
                                " outside 1..1000");
  }
  s.width = width;
  s.height = height;
  s.coded_width = (width + 1) & ~1;
  s.coded_height = (height + 1) & ~1;

  // libx264 prints its statistics at the default (info) level for every
  // file; a program that writes many videos keeps only warnings.
  if (av_log_get_level() == AV_LOG_INFO) av_log_set_level(AV_LOG_WARNING);
  try {
    int rc = avformat_alloc_output_context2(&s.format, nullptr, "mp4", s.tmp_path.c_str());
    if (rc < 0 || s.format == nullptr) s.fail("no MP4 muxer", rc);
    const AVCodec* encoder = nullptr;
    if (const char* forced = std::getenv("CLAP_VIDEO_CODEC")) {
      if (std::strcmp(forced, "libx264") != 0 && std::strcmp(forced, "mpeg4") != 0) {
        s.fail(std::string("CLAP_VIDEO_CODEC must be libx264 or mpeg4, not ") + forced, 0);
      }
      encoder = avcodec_find_encoder_by_name(forced);
      if (encoder == nullptr) s.fail(std::string("this libavcodec has no ") + forced + " encoder", 0);
    } else {
      encoder = avcodec_find_encoder_by_name("libx264");
      if (encoder == nullptr) encoder = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
      if (encoder == nullptr) s.fail("neither libx264 nor mpeg4 encoder in libavcodec", 0);
    }
    s.stream = avformat_new_stream(s.format, nullptr);
    s.codec = avcodec_alloc_context3(encoder);
    if (s.stream == nullptr || s.codec == nullptr) s.fail("out of memory", 0);
    s.codec->width = s.coded_width;
    s.codec->height = s.coded_height;
    s.codec->pix_fmt = AV_PIX_FMT_YUV420P;
    s.codec->time_base = AVRational{1, fps};
    s.codec->framerate = AVRational{fps, 1};
    s.codec->gop_size = 2 * fps;
    s.codec->max_b_frames = 0;  // frames are shown as they come, no reorder delay
    if (encoder->id == AV_CODEC_ID_H264) {
      av_opt_set(s.codec->priv_data, "preset", "veryfast", 0);
      av_opt_set(s.codec->priv_data, "crf", "20", 0);
    } else {
      s.codec->bit_rate = std::max<int64_t>(400'000, int64_t{4} * s.coded_width * s.coded_height * fps / 10);
    }
    if (s.format->oformat->flags & AVFMT_GLOBALHEADER) s.codec->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    rc = avcodec_open2(s.codec, encoder, nullptr);
    if (rc < 0) s.fail(std::string("cannot open encoder ") + encoder->name, rc);
    rc = avcodec_parameters_from_context(s.stream->codecpar, s.codec);
    if (rc < 0) s.fail("avcodec_parameters_from_context", rc);
    s.stream->time_base = s.codec->time_base;

    rc = avio_open(&s.format->pb, s.tmp_path.c_str(), AVIO_FLAG_WRITE);
    if (rc < 0) s.fail("cannot open " + s.tmp_path.string() + " for writing", rc);
    rc = avformat_write_header(s.format, nullptr);
    if (rc < 0) s.fail("avformat_write_header", rc);

    s.frame = av_frame_alloc();
    s.packet = av_packet_alloc();
    if (s.frame == nullptr || s.packet == nullptr) s.fail("out of memory", 0);
    s.frame->format = AV_PIX_FMT_YUV420P;
    s.frame->width = s.coded_width;
    s.frame->height = s.coded_height;
    rc = av_frame_get_buffer(s.frame, 0);
    if (rc < 0) s.fail("av_frame_get_buffer", rc);
    s.sws = sws_getContext(s.coded_width, s.coded_height, AV_PIX_FMT_RGB24, s.coded_width,
                           s.coded_height, AV_PIX_FMT_YUV420P, SWS_BILINEAR, nullptr, nullptr,
                           nullptr);
    if (s.sws == nullptr) s.fail("sws_getContext", 0);
    s.padded.resize(static_cast<std::size_t>(s.coded_width) * s.coded_height * 3);
    s.open = true;
  } catch (...) {
    s.release();
    std::error_code ignored;
    std::filesystem::remove(s.tmp_path, ignored);
    throw;
  }
}

VideoWriter::~VideoWriter() {
  try {
    close();
  } catch (...) {
    // A destructor must not throw; close() explicitly to see the error.
    impl_->release();
  }
}

void VideoWriter::write(const robot::Image& frame) {
  Impl& s = *impl_;
  if (!s.open) throw std::logic_error("VideoWriter " + s.path.string() + ": write after close");
  detail::check_image(frame, "VideoWriter " + s.path.string());
  if (frame.width != s.width || frame.height != s.height) {
    throw std::invalid_argument("VideoWriter " + s.path.string() + ": frame is " +
                                std::to_string(frame.width) + "x" + std::to_string(frame.height) +
                                ", the video " + std::to_string(s.width) + "x" +
                                std::to_string(s.height));
  }
  // Copy into the even-sized buffer, repeating the last column and row.
  const std::size_t in_row = static_cast<std::size_t>(s.width) * 3;
  const std::size_t out_row = static_cast<std::size_t>(s.coded_width) * 3;
  for (int y = 0; y < s.coded_height; ++y) {
    const std::uint8_t* src = frame.rgb.data() + in_row * std::min(y, s.height - 1);
    std::uint8_t* dst = s.padded.data() + out_row * y;
    std::memcpy(dst, src, in_row);
    if (s.coded_width != s.width) std::memcpy(dst + in_row, src + in_row - 3, 3);
  }
  int rc = av_frame_make_writable(s.frame);
  if (rc < 0) s.fail("av_frame_make_writable", rc);
  const std::uint8_t* src_planes[1] = {s.padded.data()};
  const int src_strides[1] = {static_cast<int>(out_row)};
  sws_scale(s.sws, src_planes, src_strides, 0, s.coded_height, s.frame->data, s.frame->linesize);
  s.frame->pts = s.frames;
  s.encode(s.frame);
  ++s.frames;
}

void VideoWriter::close() {
  Impl& s = *impl_;
  if (!s.open) return;
  s.open = false;
  try {
    s.encode(nullptr);
    const int rc = av_write_trailer(s.format);
    if (rc < 0) s.fail("av_write_trailer", rc);
    avio_closep(&s.format->pb);
    s.release();
    std::filesystem::rename(s.tmp_path, s.path);
  } catch (...) {
    s.release();
    std::error_code ignored;
    std::filesystem::remove(s.tmp_path, ignored);
    throw;
  }
}

int VideoWriter::frames_written() const { return impl_->frames; }

}  // namespace clap::viz
