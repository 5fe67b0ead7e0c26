// Line plots rendered with the raster kit (canvas.h): axes with 1-2-5 ticks
// and labels, a title, several series with a legend, shaded bands (e.g.
// inter-quartile ranges), horizontal reference lines (e.g. eq. 1's
// thresholds) and stepped series for discrete states (e.g. the contact
// regime over a trial, Fig. 3b). Used for loss curves, regime traces and
// dwell plots (Fig. 5b).
//
//   viz::LinePlot plot(800, 400);
//   plot.title("Training loss").x_label("step").y_label("loss").log_y();
//   plot.add_series("train", steps, loss, viz::series_colour(0));
//   plot.add_band(xs, q25, q75, viz::series_colour(0));
//   plot.add_hline(2.1, "V_seal");
//   plot.save_png("loss.png");
//
// Series lengths are checked when added (std::invalid_argument names the
// series). Non-finite values leave gaps. Ranges default to the data's
// (padded 5%, always including reference lines).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "clap/viz/canvas.h"

namespace clap::viz {

class LinePlot {
 public:
  // Throws std::invalid_argument below 160 x 120 pixels.
  LinePlot(int width, int height);

  LinePlot& title(std::string text);
  LinePlot& x_label(std::string text);
  LinePlot& y_label(std::string text);
  // Fixed axis ranges (otherwise from the data); lo < hi.
  LinePlot& x_range(double lo, double hi);
  LinePlot& y_range(double lo, double hi);
  // Logarithmic y (decade ticks); non-positive values leave gaps.
  LinePlot& log_y(bool on = true);
  // Named ticks instead of numeric ones, e.g. {{0, "open"}, {1, "leaking"}, {2, "sealed"}}.
  LinePlot& y_ticks(std::vector<std::pair<double, std::string>> ticks);
  LinePlot& legend(bool on);

  // A polyline through (xs[i], ys[i]).
  LinePlot& add_series(std::string name, std::vector<double> xs, std::vector<double> ys,
                       Colour colour, double thickness = 2.0);
  // A stepped series: ys[i] holds from xs[i] until xs[i + 1] (the last value
  // is drawn as a point-width step).
  LinePlot& add_step_series(std::string name, std::vector<double> xs, std::vector<double> ys,
                            Colour colour, double thickness = 2.0);
  // A shaded band between lo[i] and hi[i]; named bands appear in the legend.
  LinePlot& add_band(std::vector<double> xs, std::vector<double> lo, std::vector<double> hi,
                     Colour colour, float alpha = 0.25f, std::string name = "");
  // A dashed horizontal line at y with its label above its left end.
  LinePlot& add_hline(double y, std::string label, Colour colour = colours::kGrey);

  Canvas render() const;
  void save_png(const std::filesystem::path& path) const;

 private:
  struct Series {
    std::string name;
    std::vector<double> xs, ys;
    Colour colour;
    double thickness;
    bool stepped;
  };
  struct Band {
    std::string name;
    std::vector<double> xs, lo, hi;
    Colour colour;
    float alpha;
  };
  struct HLine {
    double y;
    std::string label;
    Colour colour;
  };

  int width_, height_;
  std::string title_, x_label_, y_label_;
  std::optional<std::pair<double, double>> x_range_, y_range_;
  bool log_y_ = false, legend_ = true;
  std::vector<std::pair<double, std::string>> y_ticks_;
  std::vector<Series> series_;
  std::vector<Band> bands_;
  std::vector<HLine> hlines_;
};

// Tick positions for [lo, hi]: multiples of 1, 2 or 5 times a power of ten,
// about `target` of them, all inside [lo, hi].
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

}  // namespace clap::viz
