// A small RGB raster kit for figures a person looks at: fills, thick lines,
// rectangles, filled polygons (bands) and text in an embedded 5x8 bitmap font.
// No plotting dependency. Coordinates are pixels, x to the right, y down,
// (0, 0) the top-left pixel's corner; pixel (i, j) covers [i, i+1) x [j, j+1).
// Drawing outside the canvas is clipped, never an error.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string_view>
#include <utility>
#include <vector>

#include "clap/robot/robot.h"

namespace clap::viz {

struct Colour {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Colour&, const Colour&) = default;
};

namespace colours {
inline constexpr Colour kWhite{255, 255, 255};
inline constexpr Colour kBlack{0, 0, 0};
inline constexpr Colour kGrey{128, 128, 128};
inline constexpr Colour kLightGrey{220, 220, 220};
inline constexpr Colour kRed{214, 39, 40};
inline constexpr Colour kGreen{44, 160, 44};
inline constexpr Colour kOrange{255, 127, 14};
inline constexpr Colour kBlue{31, 119, 180};
inline constexpr Colour kPurple{148, 103, 189};
inline constexpr Colour kBrown{140, 86, 75};
}  // namespace colours

// The i-th colour of a fixed, distinguishable cycle (wraps around).
Colour series_colour(int i);

// The embedded font: 5x8 glyphs for printable ASCII (32..126); anything else
// draws as '?'. At integer `scale` a character advances 6 * scale pixels and
// a line is 10 * scale pixels high.
inline constexpr int kGlyphWidth = 5, kGlyphHeight = 8, kGlyphAdvance = 6, kLineHeight = 10;
int text_width(std::string_view text, int scale = 1);   // widest line, pixels
int text_height(std::string_view text, int scale = 1);  // lines * kLineHeight * scale

struct Point {
  double x = 0, y = 0;
};

class Canvas {
 public:
  // Throws std::invalid_argument unless 1 <= width, height <= 16384.
  Canvas(int width, int height, Colour background = colours::kWhite);
  // Draws over a copy of `image` (throws on a malformed image).
  explicit Canvas(robot::Image image);

  int width() const { return image_.width; }
  int height() const { return image_.height; }

  void fill(Colour c);  // the whole canvas, or the clip rectangle
  Colour at(int x, int y) const;  // throws std::out_of_range outside
  // Sets one pixel, blended over the old one with `alpha` in [0, 1].
  void set(int x, int y, Colour c, float alpha = 1.0f);

  // Every pixel whose centre lies within thickness / 2 (at least 0.5) of the
  // segment is set: round caps, no gaps at any slope.
  void line(Point a, Point b, Colour c, double thickness = 1.0, float alpha = 1.0f);
  // A polyline; `dash` > 0 draws dashes and gaps of that many pixels.
  void polyline(const std::vector<Point>& points, Colour c, double thickness = 1.0,
                double dash = 0.0);
  // Outline of the w x h rectangle at (x, y), `thickness` pixels inwards.
  void rect(int x, int y, int w, int h, Colour c, int thickness = 1);
  void fill_rect(int x, int y, int w, int h, Colour c, float alpha = 1.0f);
  // Even-odd fill of pixels whose centres are inside the polygon.
  void fill_polygon(const std::vector<Point>& polygon, Colour c, float alpha = 1.0f);
  // Text with its top-left corner at (x, y); '\n' starts a new line.
  void text(int x, int y, std::string_view text, Colour c, int scale = 1);
  // Text rotated 90 degrees counter-clockwise (reads bottom to top), its
  // bounding box's top-left at (x, y): for y-axis labels.
  void text_vertical(int x, int y, std::string_view text, Colour c, int scale = 1);
  // Restricts all drawing to the w x h rectangle at (x, y) until unclip().
  void clip(int x, int y, int w, int h);
  void unclip();
  // Copies `image` with its top-left at (x, y), clipped.
  void blit(const robot::Image& image, int x, int y);

  const robot::Image& image() const { return image_; }
  robot::Image take() { return std::move(image_); }
  void save_png(const std::filesystem::path& path) const;

 private:
  robot::Image image_;
  int clip_x0_ = 0, clip_y0_ = 0, clip_x1_ = 0, clip_y1_ = 0;  // [x0, x1) x [y0, y1)
};

}  // namespace clap::viz
