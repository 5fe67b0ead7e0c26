// Rasterisation by pixel-centre tests: a pixel belongs to a line when its
// centre is within half the thickness of the segment, to a polygon when its
// centre is inside (even-odd). Simple, exact at every slope, and fast enough
// for figures of a few hundred thousand pixels.
#include "clap/viz/canvas.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "clap/viz/image_io.h"
#include "font.h"
#include "internal.h"

namespace clap::viz {
namespace {

constexpr int kMaxSide = 16384;

std::uint8_t mix(std::uint8_t under, std::uint8_t over, float alpha) {
  return static_cast<std::uint8_t>(std::lround(under + (over - under) * alpha));
}

// Squared distance from p to the segment ab.
double distance2(Point p, Point a, Point b) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((p.x - a.x) * dx + (p.y - a.y) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double ex = a.x + t * dx - p.x, ey = a.y + t * dy - p.y;
  return ex * ex + ey * ey;
}

// Splits `text` at '\n'.
std::vector<std::string_view> lines_of(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t start = 0;
  while (true) {
    const std::size_t end = text.find('\n', start);
    lines.push_back(text.substr(start, end == std::string_view::npos ? end : end - start));
    if (end == std::string_view::npos) return lines;
    start = end + 1;
  }
}

}  // namespace

Colour series_colour(int i) {
  static constexpr Colour kCycle[] = {colours::kBlue,   colours::kOrange, colours::kGreen,
                                      colours::kRed,    colours::kPurple, colours::kBrown,
                                      Colour{227, 119, 194}, Colour{23, 190, 207}};
  constexpr int n = sizeof(kCycle) / sizeof(kCycle[0]);
  return kCycle[((i % n) + n) % n];
}

int text_width(std::string_view text, int scale) {
  std::size_t widest = 0;
  for (std::string_view line : lines_of(text)) widest = std::max(widest, line.size());
  if (widest == 0) return 0;
  // The last character needs no trailing gap.
  return (static_cast<int>(widest) * kGlyphAdvance - (kGlyphAdvance - kGlyphWidth)) * scale;
}

int text_height(std::string_view text, int scale) {
  return static_cast<int>(lines_of(text).size()) * kLineHeight * scale;
}

Canvas::Canvas(int width, int height, Colour background) {
  if (width < 1 || height < 1 || width > kMaxSide || height > kMaxSide) {
    throw std::invalid_argument("Canvas: size " + std::to_string(width) + "x" +
                                std::to_string(height) + " outside 1..16384");
  }
  image_.width = width;
  image_.height = height;
  image_.rgb.resize(static_cast<std::size_t>(width) * height * 3);
  unclip();
  fill(background);
}

Canvas::Canvas(robot::Image image) : image_(std::move(image)) {
  detail::check_image(image_, "Canvas");
  unclip();
}

void Canvas::clip(int x, int y, int w, int h) {
  clip_x0_ = std::clamp(x, 0, width());
  clip_y0_ = std::clamp(y, 0, height());
  clip_x1_ = std::clamp(x + std::max(0, w), clip_x0_, width());
  clip_y1_ = std::clamp(y + std::max(0, h), clip_y0_, height());
}

void Canvas::unclip() {
  clip_x0_ = clip_y0_ = 0;
  clip_x1_ = width();
  clip_y1_ = height();
}

void Canvas::fill(Colour c) { fill_rect(0, 0, width(), height(), c); }

Colour Canvas::at(int x, int y) const {
  if (x < 0 || y < 0 || x >= width() || y >= height()) {
    throw std::out_of_range("Canvas::at(" + std::to_string(x) + ", " + std::to_string(y) +
                            ") outside " + std::to_string(width()) + "x" +
                            std::to_string(height()));
  }
  const std::uint8_t* p = &image_.rgb[(static_cast<std::size_t>(y) * width() + x) * 3];
  return {p[0], p[1], p[2]};
}

void Canvas::set(int x, int y, Colour c, float alpha) {
  if (x < clip_x0_ || y < clip_y0_ || x >= clip_x1_ || y >= clip_y1_ || alpha <= 0.0f) return;
  std::uint8_t* p = &image_.rgb[(static_cast<std::size_t>(y) * width() + x) * 3];
  if (alpha >= 1.0f) {
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
  } else {
    p[0] = mix(p[0], c.r, alpha);
    p[1] = mix(p[1], c.g, alpha);
    p[2] = mix(p[2], c.b, alpha);
  }
}

void Canvas::line(Point a, Point b, Colour c, double thickness, float alpha) {
  if (!std::isfinite(a.x) || !std::isfinite(a.y) || !std::isfinite(b.x) || !std::isfinite(b.y)) {
    return;  // a NaN in a series leaves a gap
  }
  const double r = std::max(0.5, thickness / 2.0);
  const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x, b.x) - r)));
  const int x1 = std::min(width() - 1, static_cast<int>(std::ceil(std::max(a.x, b.x) + r)));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y, b.y) - r)));
  const int y1 = std::min(height() - 1, static_cast<int>(std::ceil(std::max(a.y, b.y) + r)));
  const double r2 = r * r;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if (distance2({x + 0.5, y + 0.5}, a, b) <= r2) set(x, y, c, alpha);
    }
  }
}

void Canvas::polyline(const std::vector<Point>& points, Colour c, double thickness, double dash) {
  if (dash <= 0) {
    for (std::size_t i = 1; i < points.size(); ++i) line(points[i - 1], points[i], c, thickness);
    return;
  }
  // Dashes continue across vertices: `travelled` is the arc length so far.
  double travelled = 0;
  for (std::size_t i = 1; i < points.size(); ++i) {
    const Point a = points[i - 1], b = points[i];
    const double len = std::hypot(b.x - a.x, b.y - a.y);
    if (!std::isfinite(len) || len == 0) continue;
    double s = 0;
    while (s < len) {
      const double phase = std::fmod(travelled + s, 2 * dash);
      const bool on = phase < dash;
      const double step = std::min(len - s, (on ? dash : 2 * dash) - phase);
      if (on) {
        const Point p{a.x + (b.x - a.x) * s / len, a.y + (b.y - a.y) * s / len};
        const Point q{a.x + (b.x - a.x) * (s + step) / len, a.y + (b.y - a.y) * (s + step) / len};
        line(p, q, c, thickness);
      }
      s += step;
    }
    travelled += len;
  }
}

void Canvas::rect(int x, int y, int w, int h, Colour c, int thickness) {
  if (w <= 0 || h <= 0) return;
  const int t = std::clamp(thickness, 1, std::min(w, h));
  fill_rect(x, y, w, t, c);
  fill_rect(x, y + h - t, w, t, c);
  fill_rect(x, y, t, h, c);
  fill_rect(x + w - t, y, t, h, c);
}

void Canvas::fill_rect(int x, int y, int w, int h, Colour c, float alpha) {
  const int xa = std::max(0, x), xb = std::min(width(), x + w);
  const int ya = std::max(0, y), yb = std::min(height(), y + h);
  for (int j = ya; j < yb; ++j) {
    for (int i = xa; i < xb; ++i) set(i, j, c, alpha);
  }
}

void Canvas::fill_polygon(const std::vector<Point>& polygon, Colour c, float alpha) {
  if (polygon.size() < 3) return;
  double ymin = polygon[0].y, ymax = polygon[0].y;
  for (const Point& p : polygon) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return;
    ymin = std::min(ymin, p.y);
    ymax = std::max(ymax, p.y);
  }
  const int j0 = std::max(0, static_cast<int>(std::floor(ymin)));
  const int j1 = std::min(height() - 1, static_cast<int>(std::ceil(ymax)));
  std::vector<double> crossings;
  for (int j = j0; j <= j1; ++j) {
    const double yc = j + 0.5;
    crossings.clear();
    for (std::size_t k = 0; k < polygon.size(); ++k) {
      const Point a = polygon[k], b = polygon[(k + 1) % polygon.size()];
      // Half-open rule: an edge counts for a <= yc < b, so shared vertices count once.
      if ((a.y <= yc && yc < b.y) || (b.y <= yc && yc < a.y)) {
        crossings.push_back(a.x + (yc - a.y) * (b.x - a.x) / (b.y - a.y));
      }
    }
    std::sort(crossings.begin(), crossings.end());
    for (std::size_t k = 0; k + 1 < crossings.size(); k += 2) {
      // Pixels whose centre x + 0.5 lies in [left, right).
      const int i0 = std::max(0, static_cast<int>(std::ceil(crossings[k] - 0.5)));
      const int i1 = std::min(width() - 1, static_cast<int>(std::ceil(crossings[k + 1] - 0.5)) - 1);
      for (int i = i0; i <= i1; ++i) set(i, j, c, alpha);
    }
  }
}

void Canvas::text(int x, int y, std::string_view text, Colour c, int scale) {
  scale = std::max(1, scale);
  int line_y = y;
  for (std::string_view line_text : lines_of(text)) {
    int cx = x;
    for (char ch : line_text) {
      for (int row = 0; row < kGlyphHeight; ++row) {
        for (int col = 0; col < kGlyphWidth; ++col) {
          if (detail::glyph_ink(ch, col, row)) {
            fill_rect(cx + col * scale, line_y + row * scale, scale, scale, c);
          }
        }
      }
      cx += kGlyphAdvance * scale;
    }
    line_y += kLineHeight * scale;
  }
}

void Canvas::text_vertical(int x, int y, std::string_view text, Colour c, int scale) {
  // Render upright on a scratch canvas, then rotate its ink 90° CCW.
  const int w = text_width(text, scale), h = text_height(text, scale);
  if (w == 0) return;
  Canvas scratch(w, h, colours::kWhite);
  scratch.text(0, 0, text, colours::kBlack, scale);
  for (int sy = 0; sy < h; ++sy) {
    for (int sx = 0; sx < w; ++sx) {
      if (scratch.at(sx, sy) == colours::kBlack) set(x + sy, y + (w - 1 - sx), c);
    }
  }
}

void Canvas::blit(const robot::Image& image, int x, int y) {
  detail::check_image(image, "Canvas::blit");
  for (int j = 0; j < image.height; ++j) {
    const int ty = y + j;
    if (ty < 0 || ty >= height()) continue;
    for (int i = 0; i < image.width; ++i) {
      const std::uint8_t* p = &image.rgb[(static_cast<std::size_t>(j) * image.width + i) * 3];
      set(x + i, ty, {p[0], p[1], p[2]});
    }
  }
}

void Canvas::save_png(const std::filesystem::path& path) const { write_png(path, image_); }

}  // namespace clap::viz
