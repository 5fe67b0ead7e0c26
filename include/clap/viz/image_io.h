// PNG and MP4 output for anything a person would rather look at than read.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "clap/robot/robot.h"

namespace clap::viz {

// Writes an RGB image as PNG, atomically (a temporary file renamed over
// `path`; missing folders are created). Throws std::invalid_argument on a
// malformed image and std::runtime_error on I/O, both naming the file.
void write_png(const std::filesystem::path& path, const robot::Image& image);
// Reads any PNG as 8-bit RGB (grey, palette and 16-bit converted, alpha
// composited over black). Throws std::runtime_error naming the file.
robot::Image read_png(const std::filesystem::path& path);

// An H.264 MP4 (libavcodec/libavformat) of same-sized RGB frames; MPEG-4
// part 2 where libavcodec has no libx264 (CLAP_VIDEO_CODEC = libx264 | mpeg4
// forces one). yuv420p: odd sizes are padded to even by repeating the last
// row/column. The file appears under `path` only when close() (or the
// destructor) has finished it; until then it is `path` + ".partial".
// Everything throws std::runtime_error / std::invalid_argument naming the file;
// write() after close() throws std::logic_error.
class VideoWriter final {
 public:
  VideoWriter(const std::filesystem::path& path, int width, int height, int fps);
  ~VideoWriter();  // finishes the file
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;
  void write(const robot::Image& frame);
  void close();
  int frames_written() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace clap::viz
