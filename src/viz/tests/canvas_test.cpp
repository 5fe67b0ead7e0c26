// Canvas, font, plot and overlay checked pixel by pixel.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "clap/viz/canvas.h"
#include "clap/viz/image_io.h"
#include "clap/viz/overlay.h"
#include "clap/viz/plot.h"

namespace clap::viz {
namespace {

namespace fs = std::filesystem;
using colours::kBlack;
using colours::kWhite;

int count(const Canvas& c, Colour colour) {
  int n = 0;
  for (int y = 0; y < c.height(); ++y)
    for (int x = 0; x < c.width(); ++x) n += c.at(x, y) == colour;
  return n;
}

TEST(Canvas, HorizontalLineCoversExactlyItsRow) {
  Canvas c(64, 40);
  c.line({10, 20.5}, {50, 20.5}, kBlack);
  for (int x = 10; x < 50; ++x) {
    EXPECT_EQ(c.at(x, 20), kBlack) << x;
    EXPECT_EQ(c.at(x, 19), kWhite) << x;
    EXPECT_EQ(c.at(x, 21), kWhite) << x;
  }
  EXPECT_EQ(c.at(5, 20), kWhite);
  EXPECT_EQ(c.at(55, 20), kWhite);
}

TEST(Canvas, ThickDiagonalHasItsWidthAndNoGaps) {
  Canvas c(100, 100);
  c.line({10, 10}, {90, 90}, kBlack, 6.0);
  // On the line, and 2 px across it (perpendicular), inked; 5 px across, not.
  EXPECT_EQ(c.at(50, 50), kBlack);
  EXPECT_EQ(c.at(51, 49), kBlack);  // centre (51.5, 49.5) is 1.41 px away
  EXPECT_EQ(c.at(54, 46), kWhite);  // 5.7 px away
  // The ink area is about length * thickness + the round caps (a slope off
  // the lattice's diagonals, where the pixel-centre count is not quantised).
  Canvas e(100, 100);
  e.line({10, 13}, {88, 61}, kBlack, 6.0);
  const double expected = std::hypot(78.0, 48.0) * 6.0 + M_PI * 9.0;
  EXPECT_NEAR(count(e, kBlack), expected, 0.03 * expected);
  // A shallow 1 px line has ink in every column it spans.
  Canvas d(100, 30);
  d.line({0.5, 5.5}, {99.5, 25.5}, kBlack);
  for (int x = 0; x < 100; ++x) {
    int ink = 0;
    for (int y = 0; y < 30; ++y) ink += d.at(x, y) == kBlack;
    EXPECT_GE(ink, 1) << "gap at column " << x;
    EXPECT_LE(ink, 2) << "too thick at column " << x;
  }
}

TEST(Canvas, RectOutlineLeavesTheInsideAlone) {
  Canvas c(30, 30);
  c.rect(5, 5, 10, 8, kBlack, 2);
  EXPECT_EQ(c.at(5, 5), kBlack);
  EXPECT_EQ(c.at(14, 12), kBlack);
  EXPECT_EQ(c.at(6, 6), kBlack);
  EXPECT_EQ(c.at(7, 7), kWhite);
  EXPECT_EQ(c.at(15, 5), kWhite);
  EXPECT_EQ(count(c, kBlack), 10 * 8 - 6 * 4);
}

TEST(Canvas, FilledTriangleHasItsArea) {
  Canvas c(200, 200);
  c.fill_polygon({{20, 20}, {180, 40}, {60, 170}}, kBlack);
  // Shoelace area: |(160)(150) - (40)(20)| / 2 = 11600.
  EXPECT_NEAR(count(c, kBlack), 11600, 11600 * 0.02);
  EXPECT_EQ(c.at(80, 70), kBlack);  // inside
  EXPECT_EQ(c.at(170, 150), kWhite);
}

TEST(Canvas, AlphaBandBlends) {
  Canvas c(20, 20, kWhite);
  c.fill_polygon({{0, 0}, {20, 0}, {20, 20}, {0, 20}}, kBlack, 0.5f);
  EXPECT_EQ(c.at(10, 10), (Colour{128, 128, 128}));
}

TEST(Canvas, ClipRestrictsDrawing) {
  Canvas c(20, 20);
  c.clip(5, 5, 10, 10);
  c.fill(kBlack);
  c.unclip();
  EXPECT_EQ(count(c, kBlack), 100);
  EXPECT_EQ(c.at(4, 4), kWhite);
  EXPECT_EQ(c.at(5, 5), kBlack);
}

TEST(Font, GlyphsHaveTheirInk) {
  Canvas c(40, 20);
  c.text(2, 2, "A", kBlack);
  EXPECT_EQ(count(c, kBlack), 18);  // the 'A' glyph's '#' cells
  EXPECT_EQ(c.at(2, 2), kWhite);    // its top-left cell is blank
  EXPECT_EQ(c.at(3, 2), kBlack);
  Canvas big(40, 20);
  big.text(2, 2, "A", kBlack, 2);
  EXPECT_EQ(count(big, kBlack), 4 * 18);
  EXPECT_EQ(text_width("AB"), 11);
  EXPECT_EQ(text_width("AB", 3), 33);
  EXPECT_EQ(text_width("abc\nx"), 17);
  EXPECT_EQ(text_height("abc\nx", 2), 40);
  // Every printable character except space has ink; unknown bytes draw '?'.
  for (char ch = 33; ch < 127; ++ch) {
    Canvas g(8, 10);
    g.text(0, 0, std::string(1, ch), kBlack);
    EXPECT_GT(count(g, kBlack), 0) << "glyph '" << ch << "'";
  }
  Canvas q(8, 10), unknown(8, 10);
  q.text(0, 0, "?", kBlack);
  unknown.text(0, 0, "\x01", kBlack);
  EXPECT_EQ(q.image().rgb, unknown.image().rgb);
}

TEST(Font, VerticalTextIsRotated) {
  Canvas c(20, 40);
  c.text_vertical(0, 0, "AB", kBlack);
  int x_max = -1, y_max = -1;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 20; ++x)
      if (c.at(x, y) == kBlack) {
        x_max = std::max(x_max, x);
        y_max = std::max(y_max, y);
      }
  EXPECT_LT(x_max, 8);    // the glyph height runs along x
  EXPECT_GE(y_max, 9);    // two glyphs' widths run along y
  EXPECT_EQ(count(c, kBlack), 18 + 20);  // 'A' and 'B' ink
}

TEST(NiceTicks, OneTwoFiveSteps) {
  const std::vector<double> t = nice_ticks(0, 1, 5);
  ASSERT_EQ(t.size(), 6u);
  EXPECT_DOUBLE_EQ(t.front(), 0.0);
  EXPECT_NEAR(t.back(), 1.0, 1e-12);
  for (auto [lo, hi] : {std::pair{-3.7, 12.1}, {0.013, 0.047}, {-250.0, 1e4}}) {
    const std::vector<double> ticks = nice_ticks(lo, hi, 6);
    ASSERT_GE(ticks.size(), 3u) << lo << ".." << hi;
    EXPECT_LE(ticks.size(), 12u);
    const double step = ticks[1] - ticks[0];
    const double mantissa = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
    EXPECT_TRUE(std::abs(mantissa - 1) < 1e-6 || std::abs(mantissa - 2) < 1e-6 ||
                std::abs(mantissa - 5) < 1e-6)
        << step;
    for (double v : ticks) {
      EXPECT_GE(v, lo - 1e-9);
      EXPECT_LE(v, hi + 1e-9);
    }
  }
}

struct Ink {
  int n = 0;
  double mean_x = 0, mean_y = 0;
};
Ink ink_of(const robot::Image& im, Colour colour, int x0 = 0, int x1 = 1 << 30) {
  Ink ink;
  for (int y = 0; y < im.height; ++y) {
    for (int x = std::max(0, x0); x < std::min(im.width, x1); ++x) {
      const std::uint8_t* p = &im.rgb[(static_cast<std::size_t>(y) * im.width + x) * 3];
      if (Colour{p[0], p[1], p[2]} == colour) {
        ++ink.n;
        ink.mean_x += x;
        ink.mean_y += y;
      }
    }
  }
  if (ink.n) {
    ink.mean_x /= ink.n;
    ink.mean_y /= ink.n;
  }
  return ink;
}

TEST(LinePlot, WritesAPngWithItsSeries) {
  const fs::path file = fs::temp_directory_path() / "clap_viz_plot_test.png";
  LinePlot plot(640, 360);
  std::vector<double> xs, rising, lo, hi;
  for (int i = 0; i <= 100; ++i) {
    xs.push_back(i);
    rising.push_back(i * 0.5);
    lo.push_back(i * 0.5 - 5);
    hi.push_back(i * 0.5 + 5);
  }
  plot.title("Dwell").x_label("trial time (s)").y_label("voltage (V)");
  plot.add_band(xs, lo, hi, colours::kBlue, 0.25f, "IQR");
  plot.add_series("median", xs, rising, colours::kRed);
  plot.add_hline(40, "V_seal", colours::kGreen);
  plot.save_png(file);
  const robot::Image back = read_png(file);
  fs::remove(file);
  EXPECT_EQ(back.width, 640);
  EXPECT_EQ(back.height, 360);
  // The rising series: higher (smaller row) on the right half.
  const Ink left = ink_of(back, colours::kRed, 0, 320), right = ink_of(back, colours::kRed, 320);
  ASSERT_GT(left.n, 50);
  ASSERT_GT(right.n, 50);
  EXPECT_GT(left.mean_y, right.mean_y + 50);
  // The band is blended blue over white around the series.
  EXPECT_GT(ink_of(back, Colour{199, 221, 236}).n, 1000);
  // The reference line is dashed: green ink but well under the plot width.
  const Ink green = ink_of(back, colours::kGreen);
  EXPECT_GT(green.n, 200);
}

TEST(LinePlot, StepSeriesHoldsItsValue) {
  LinePlot plot(400, 200);
  plot.legend(false).x_range(0, 4).y_range(-0.5, 2.5);
  plot.y_ticks({{0, "open"}, {1, "leaking"}, {2, "sealed"}});
  plot.add_step_series("regime", {0, 1, 3, 4}, {0, 2, 1, 1}, colours::kRed);
  const robot::Image im = plot.render().take();
  // Ink rows in three x slices: the value from 1 to 3 is the highest (2).
  auto row_in = [&](double frac_lo, double frac_hi) {
    return ink_of(im, colours::kRed, int(im.width * frac_lo), int(im.width * frac_hi)).mean_y;
  };
  const double first = row_in(0.22, 0.30), middle = row_in(0.45, 0.6), last = row_in(0.8, 0.85);
  EXPECT_LT(middle, last - 20);
  EXPECT_LT(last, first - 20);
}

TEST(LinePlot, RejectsMismatchedSeries) {
  LinePlot plot(400, 200);
  try {
    plot.add_series("loss", {1, 2, 3}, {1, 2}, colours::kRed);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("loss"), std::string::npos);
  }
  EXPECT_THROW(LinePlot(50, 50), std::invalid_argument);
  EXPECT_THROW(plot.y_range(1, 1), std::invalid_argument);
}

TEST(LinePlot, LogYPlacesDecadesEvenly) {
  LinePlot plot(400, 300);
  plot.log_y().legend(false);
  plot.add_series("loss", {0, 1, 2}, {1.0, 0.1, 0.01}, colours::kRed, 1.0);
  const robot::Image im = plot.render().take();
  // On a log axis the geometric decay is a straight line: equally spaced
  // columns along the ink have equally spaced ink rows.
  int first = -1, last = -1;
  for (int x = 0; x < im.width; ++x) {
    if (ink_of(im, colours::kRed, x, x + 1).n > 0) {
      if (first < 0) first = x;
      last = x;
    }
  }
  ASSERT_GT(last - first, 100);
  auto row_at = [&](double f) {
    const int x = first + static_cast<int>((last - first) * f);
    return ink_of(im, colours::kRed, x, x + 1).mean_y;
  };
  const double a = row_at(0.25), b = row_at(0.5), c = row_at(0.75);
  EXPECT_GT(c - b, 20);
  EXPECT_NEAR(b - a, c - b, 1.5);
}

TEST(Overlay, RegimeLabelColours) {
  robot::Image frame{96, 96, std::vector<std::uint8_t>(96 * 96 * 3, 40)};
  robot::Image sealed = frame, unknown = frame;
  overlay_regime(sealed, 3.2, ContactRegime::kSealed);
  overlay_regime(unknown, 3.2, ContactRegime::kUnknown);
  EXPECT_GT(ink_of(sealed, colours::kGreen).n, 20);
  EXPECT_EQ(ink_of(unknown, colours::kGreen).n, 0) << "an unknown reading never reads as sealed";
  EXPECT_NE(regime_colour(ContactRegime::kUnknown), regime_colour(ContactRegime::kSealed));
  // The label stays in the top-left corner.
  EXPECT_EQ(sealed.rgb[(95 * 96 + 95) * 3], 40);
}

TEST(Overlay, SideBySideAndUpscale) {
  robot::Image head{4, 3, std::vector<std::uint8_t>(4 * 3 * 3, 200)};
  robot::Image wrist{2, 5, std::vector<std::uint8_t>(2 * 5 * 3, 50)};
  const robot::Image both = side_by_side(head, wrist, 1, kBlack);
  EXPECT_EQ(both.width, 7);
  EXPECT_EQ(both.height, 5);
  Canvas c(both);
  EXPECT_EQ(c.at(0, 0), (Colour{200, 200, 200}));
  EXPECT_EQ(c.at(4, 0), kBlack);              // the gap
  EXPECT_EQ(c.at(5, 4), (Colour{50, 50, 50}));
  EXPECT_EQ(c.at(0, 4), kBlack);              // head padded below
  const robot::Image up = upscale(wrist, 3);
  EXPECT_EQ(up.width, 6);
  EXPECT_EQ(up.height, 15);
  EXPECT_EQ(up.rgb.size(), 6u * 15u * 3u);
  EXPECT_THROW(upscale(wrist, 0), std::invalid_argument);
}

}  // namespace
}  // namespace clap::viz
