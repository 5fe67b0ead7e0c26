// PNG and MP4 output for anything a person would rather look at than read.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "clap/robot/robot.h"

namespace clap::viz {

// Writes an RGB image as PNG. Throws std::runtime_error naming the file.
void write_png(const std::filesystem::path& path, const robot::Image& image);
robot::Image read_png(const std::filesystem::path& path);

// An H.264 MP4 (libavcodec/libavformat) of same-sized RGB frames.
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
