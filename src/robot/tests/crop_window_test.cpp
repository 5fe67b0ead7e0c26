// The real arm's fovea is cut from the head frame: the window's pixels must
// be the frame's pixels at the window's place, at the window's scale.
#include <gtest/gtest.h>

#include <stdexcept>

#include "clap/robot/devices.h"

namespace clap::robot {
namespace {

// A 200 x 100 frame whose red channel is the column / 2 and green the row:
// a crop's pixel says where in the frame it was sampled.
Image ramp() {
  Image im;
  im.width = 200;
  im.height = 100;
  im.rgb.resize(200 * 100 * 3);
  for (int r = 0; r < 100; ++r)
    for (int c = 0; c < 200; ++c) {
      auto* p = &im.rgb[(static_cast<std::size_t>(r) * 200 + c) * 3];
      p[0] = static_cast<std::uint8_t>(c / 2);
      p[1] = static_cast<std::uint8_t>(r);
      p[2] = 0;
    }
  return im;
}

TEST(CropWindow, TakesTheWindowsPixelsAtItsScale) {
  const Image frame = ramp();
  // Half-size 0.5 about (0.5, -0.5): y from -1 to 0 is rows 0..50; x from 0
  // to 1 (one unit = 50 px: the height's half) is columns 100..150.
  const Image crop = crop_window(frame, {{0.5, -0.5}, 0.5}, 10);
  ASSERT_EQ(crop.width, 10);
  ASSERT_EQ(crop.height, 10);
  const auto at = [&](int r, int c, int ch) { return static_cast<int>(crop.rgb[(r * 10 + c) * 3 + ch]); };
  // Crop pixel (r, c) samples frame row 5 r + 2.5 and column 100 + 5 c + 2.5.
  EXPECT_NEAR(at(0, 0, 1), 2, 1);
  EXPECT_NEAR(at(9, 0, 1), 47, 1);
  EXPECT_NEAR(at(0, 0, 0), 51, 1);
  EXPECT_NEAR(at(0, 9, 0), 73, 1);
  // The whole height, centred: the middle 100 columns.
  const Image whole = crop_window(frame, {{0.0, 0.0}, 1.0}, 100);
  EXPECT_NEAR(whole.rgb[(50 * 100 + 0) * 3], 25, 1);
  EXPECT_NEAR(whole.rgb[(50 * 100 + 99) * 3], 74, 1);
}

TEST(CropWindow, EdgesRepeatAndBadInputIsRefused) {
  const Image frame = ramp();
  const Image past = crop_window(frame, {{0.0, -1.5}, 0.25}, 4);  // entirely above the frame
  for (int c = 0; c < 4; ++c) EXPECT_EQ(past.rgb[c * 3 + 1], 0);
  EXPECT_THROW(crop_window(Image{}, {{0, 0}, 0.5}, 8), std::invalid_argument);
  EXPECT_THROW(crop_window(frame, {{0, 0}, 0.0}, 8), std::invalid_argument);
  EXPECT_THROW(crop_window(frame, {{0, 0}, 0.5}, 0), std::invalid_argument);
}

}  // namespace
}  // namespace clap::robot
