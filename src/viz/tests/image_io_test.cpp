// PNG round trips and MP4 files read back with libavformat/libavcodec.
#include <gtest/gtest.h>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
}

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "clap/viz/image_io.h"

namespace clap::viz {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir() {
  fs::path dir = fs::temp_directory_path() /
                 ("clap_viz_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                  "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::create_directories(dir);
  return dir;
}

// A frame whose pixels encode their coordinates and the frame index.
robot::Image pattern(int w, int h, int index) {
  robot::Image im{w, h, std::vector<std::uint8_t>(static_cast<std::size_t>(w) * h * 3)};
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      std::uint8_t* p = &im.rgb[(static_cast<std::size_t>(y) * w + x) * 3];
      p[0] = static_cast<std::uint8_t>(x * 255 / std::max(1, w - 1));
      p[1] = static_cast<std::uint8_t>(y * 255 / std::max(1, h - 1));
      p[2] = static_cast<std::uint8_t>((index * 8) & 0xff);
    }
  }
  return im;
}

TEST(Png, RoundTripIsExact) {
  const fs::path file = temp_dir() / "pattern.png";
  const robot::Image original = pattern(37, 21, 5);  // odd sizes on purpose
  write_png(file, original);
  const robot::Image back = read_png(file);
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 21);
  EXPECT_EQ(back.rgb, original.rgb);
  fs::remove_all(file.parent_path());
}

TEST(Png, ErrorsNameTheFile) {
  const fs::path dir = temp_dir();
  const fs::path missing = dir / "missing.png";
  try {
    read_png(missing);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos) << e.what();
  }
  const fs::path not_png = dir / "not_a.png";
  std::ofstream(not_png) << "plain text, not a PNG";
  try {
    read_png(not_png);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not_a.png"), std::string::npos) << e.what();
  }
  robot::Image bad{4, 4, std::vector<std::uint8_t>(10)};
  try {
    write_png(dir / "bad.png", bad);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bad.png"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "bad.png"));
  // A missing folder is created; a folder that is a file is an error.
  write_png(dir / "new_dir" / "x.png", pattern(4, 4, 0));
  EXPECT_TRUE(fs::exists(dir / "new_dir" / "x.png"));
  EXPECT_THROW(write_png(not_png / "x.png", pattern(4, 4, 0)), std::runtime_error);
  fs::remove_all(dir);
}

struct VideoFacts {
  std::string codec;
  int width = 0, height = 0;
  int frames = 0;
  double duration_s = 0;
  double first_frame_mean_luma = 0;  // of the decoded first frame
};

VideoFacts inspect(const fs::path& file) {
  VideoFacts facts;
  AVFormatContext* fmt = nullptr;
  if (avformat_open_input(&fmt, file.c_str(), nullptr, nullptr) < 0) {
    ADD_FAILURE() << "cannot open " << file;
    return facts;
  }
  avformat_find_stream_info(fmt, nullptr);
  const int index = av_find_best_stream(fmt, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  EXPECT_GE(index, 0);
  AVStream* stream = fmt->streams[index];
  const AVCodec* decoder = avcodec_find_decoder(stream->codecpar->codec_id);
  facts.codec = decoder ? decoder->name : "?";
  facts.width = stream->codecpar->width;
  facts.height = stream->codecpar->height;
  if (stream->duration != AV_NOPTS_VALUE) facts.duration_s = stream->duration * av_q2d(stream->time_base);
  AVCodecContext* dec = avcodec_alloc_context3(decoder);
  avcodec_parameters_to_context(dec, stream->codecpar);
  avcodec_open2(dec, decoder, nullptr);
  AVPacket* pkt = av_packet_alloc();
  AVFrame* frame = av_frame_alloc();
  auto drain = [&] {
    while (avcodec_receive_frame(dec, frame) == 0) {
      if (facts.frames == 0) {
        double sum = 0;
        for (int y = 0; y < frame->height; ++y)
          for (int x = 0; x < frame->width; ++x) sum += frame->data[0][y * frame->linesize[0] + x];
        facts.first_frame_mean_luma = sum / (frame->width * frame->height);
      }
      ++facts.frames;
    }
  };
  while (av_read_frame(fmt, pkt) >= 0) {
    if (pkt->stream_index == index) {
      avcodec_send_packet(dec, pkt);
      drain();
    }
    av_packet_unref(pkt);
  }
  avcodec_send_packet(dec, nullptr);
  drain();
  av_frame_free(&frame);
  av_packet_free(&pkt);
  avcodec_free_context(&dec);
  avformat_close_input(&fmt);
  return facts;
}

TEST(Video, ThirtyFramesAtThirtyFpsLastOneSecond) {
  const fs::path file = temp_dir() / "clip.mp4";
  {
    VideoWriter video(file, 64, 48, 30);
    for (int i = 0; i < 30; ++i) video.write(pattern(64, 48, i));
    EXPECT_EQ(video.frames_written(), 30);
    EXPECT_FALSE(fs::exists(file)) << "the final name appears only once the file is complete";
    video.close();
    video.close();  // idempotent
  }
  const VideoFacts facts = inspect(file);
  EXPECT_TRUE(facts.codec == "h264" || facts.codec == "mpeg4") << facts.codec;
  EXPECT_EQ(facts.width, 64);
  EXPECT_EQ(facts.height, 48);
  EXPECT_EQ(facts.frames, 30);
  EXPECT_NEAR(facts.duration_s, 1.0, 0.05);
  fs::remove_all(file.parent_path());
}

TEST(Video, OddSizesArePaddedAndColoursSurvive) {
  const fs::path file = temp_dir() / "odd.mp4";
  {
    VideoWriter video(file, 33, 17, 10);
    // Mid-grey frames: luma ~ 16 + 219 * 128 / 255 ~ 126 in yuv420p limited range.
    robot::Image grey{33, 17, std::vector<std::uint8_t>(33 * 17 * 3, 128)};
    for (int i = 0; i < 5; ++i) video.write(grey);
    EXPECT_THROW(video.write(pattern(32, 16, 0)), std::invalid_argument);
  }  // the destructor finishes the file
  const VideoFacts facts = inspect(file);
  EXPECT_EQ(facts.width, 34);
  EXPECT_EQ(facts.height, 18);
  EXPECT_EQ(facts.frames, 5);
  EXPECT_NEAR(facts.duration_s, 0.5, 0.05);
  EXPECT_NEAR(facts.first_frame_mean_luma, 126, 4);
  fs::remove_all(file.parent_path());
}

TEST(Video, Mpeg4FallbackWritesTheSameFrames) {
  const fs::path file = temp_dir() / "fallback.mp4";
  setenv("CLAP_VIDEO_CODEC", "mpeg4", 1);
  {
    VideoWriter video(file, 48, 32, 15);
    for (int i = 0; i < 15; ++i) video.write(pattern(48, 32, i));
  }
  unsetenv("CLAP_VIDEO_CODEC");
  const VideoFacts facts = inspect(file);
  EXPECT_EQ(facts.codec, "mpeg4");
  EXPECT_EQ(facts.frames, 15);
  EXPECT_NEAR(facts.duration_s, 1.0, 0.05);
  fs::remove_all(file.parent_path());
}

TEST(Video, BadArgumentsNameTheFile) {
  const fs::path dir = temp_dir();
  try {
    VideoWriter video(dir / "zero.mp4", 0, 10, 30);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("zero.mp4"), std::string::npos);
  }
  EXPECT_THROW(VideoWriter(dir / "fps.mp4", 10, 10, 0), std::invalid_argument);
  try {
    VideoWriter video(dir / "no_such_dir" / "x.mp4", 16, 16, 30);  // not created
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("x.mp4"), std::string::npos);
  }
  VideoWriter video(dir / "closed.mp4", 16, 16, 30);
  video.close();
  EXPECT_THROW(video.write(pattern(16, 16, 0)), std::logic_error);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace clap::viz
