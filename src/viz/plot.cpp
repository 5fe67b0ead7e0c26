// LinePlot lays out margins from the text it has to show, maps data to the
// plot rectangle (log10 on y when asked) and draws back to front: grid,
// bands, reference lines, series, frame, labels, legend.
#include "clap/viz/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace clap::viz {
namespace {

constexpr Colour kGridColour{232, 232, 232};

void check_lengths(const std::string& what, const std::string& name, std::size_t n,
                   std::initializer_list<std::size_t> others) {
  for (std::size_t m : others) {
    if (m != n) {
      throw std::invalid_argument("LinePlot: " + what + " \"" + name + "\" has " +
                                  std::to_string(n) + " x values but " + std::to_string(m) +
                                  " y values");
    }
  }
}

// Formats a tick value with as many decimals as the tick spacing needs.
std::string format_tick(double v, double step) {
  if (std::abs(v) < step * 1e-9) v = 0.0;
  char buf[32];
  const double mag = std::max(std::abs(v), step);
  if (mag >= 1e5 || step < 1e-3) {
    std::snprintf(buf, sizeof buf, "%.3g", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  }
  return buf;
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return lo > hi; }
  // A usable non-empty interval: a single value grows to +-0.5 (or +-10%).
  void settle(double pad_fraction) {
    if (empty()) {
      lo = 0;
      hi = 1;
      return;
    }
    if (hi - lo <= 0) {
      const double half = lo == 0 ? 0.5 : std::abs(lo) * 0.1;
      lo -= half;
      hi += half;
      return;
    }
    const double pad = (hi - lo) * pad_fraction;
    lo -= pad;
    hi += pad;
  }
};

}  // namespace

std::vector<double> nice_ticks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!std::isfinite(lo) || !std::isfinite(hi) || hi <= lo || target < 1) return ticks;
  const double raw = (hi - lo) / target;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = power;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * power;
    if (step >= raw) break;
  }
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (double t = first; t <= hi + step * 1e-9; t += step) {
    ticks.push_back(std::abs(t) < step * 1e-9 ? 0.0 : t);
  }
  return ticks;
}

LinePlot::LinePlot(int width, int height) : width_(width), height_(height) {
  if (width < 160 || height < 120 || width > 16384 || height > 16384) {
    throw std::invalid_argument("LinePlot: size " + std::to_string(width) + "x" +
                                std::to_string(height) + " outside 160x120..16384x16384");
  }
}

LinePlot& LinePlot::title(std::string text) {
  title_ = std::move(text);
  return *this;
}
LinePlot& LinePlot::x_label(std::string text) {
  x_label_ = std::move(text);
  return *this;
}
LinePlot& LinePlot::y_label(std::string text) {
  y_label_ = std::move(text);
  return *this;
}
LinePlot& LinePlot::x_range(double lo, double hi) {
  if (!(lo < hi)) throw std::invalid_argument("LinePlot::x_range: need lo < hi");
  x_range_ = {lo, hi};
  return *this;
}
LinePlot& LinePlot::y_range(double lo, double hi) {
  if (!(lo < hi)) throw std::invalid_argument("LinePlot::y_range: need lo < hi");
  y_range_ = {lo, hi};
  return *this;
}
LinePlot& LinePlot::log_y(bool on) {
  log_y_ = on;
  return *this;
}
LinePlot& LinePlot::y_ticks(std::vector<std::pair<double, std::string>> ticks) {
  y_ticks_ = std::move(ticks);
  return *this;
}
LinePlot& LinePlot::legend(bool on) {
  legend_ = on;
  return *this;
}

LinePlot& LinePlot::add_series(std::string name, std::vector<double> xs, std::vector<double> ys,
                               Colour colour, double thickness) {
  check_lengths("series", name, xs.size(), {ys.size()});
  series_.push_back({std::move(name), std::move(xs), std::move(ys), colour, thickness, false});
  return *this;
}

LinePlot& LinePlot::add_step_series(std::string name, std::vector<double> xs,
                                    std::vector<double> ys, Colour colour, double thickness) {
  check_lengths("step series", name, xs.size(), {ys.size()});
  series_.push_back({std::move(name), std::move(xs), std::move(ys), colour, thickness, true});
  return *this;
}

LinePlot& LinePlot::add_band(std::vector<double> xs, std::vector<double> lo,
                             std::vector<double> hi, Colour colour, float alpha,
                             std::string name) {
  check_lengths("band", name, xs.size(), {lo.size(), hi.size()});
  bands_.push_back({std::move(name), std::move(xs), std::move(lo), std::move(hi), colour, alpha});
  return *this;
}

LinePlot& LinePlot::add_hline(double y, std::string label, Colour colour) {
  hlines_.push_back({y, std::move(label), colour});
  return *this;
}

Canvas LinePlot::render() const {
  const int s = width_ >= 560 && height_ >= 240 ? 2 : 1;  // text scale
  const auto ty = [&](double y) {
    if (!log_y_) return y;
    return y > 0 ? std::log10(y) : std::numeric_limits<double>::quiet_NaN();
  };

  // Data ranges (y in the transformed space).
  Range xr, yr;
  for (const Series& se : series_) {
    for (double x : se.xs) xr.add(x);
    for (double y : se.ys) yr.add(ty(y));
  }
  for (const Band& b : bands_) {
    for (double x : b.xs) xr.add(x);
    for (double y : b.lo) yr.add(ty(y));
    for (double y : b.hi) yr.add(ty(y));
  }
  for (const HLine& h : hlines_) yr.add(ty(h.y));
  for (const auto& [v, label] : y_ticks_) yr.add(ty(v));
  if (x_range_) {
    xr.lo = x_range_->first;
    xr.hi = x_range_->second;
  } else {
    xr.settle(0.0);
  }
  if (y_range_) {
    yr.lo = ty(y_range_->first);
    yr.hi = ty(y_range_->second);
    if (!(yr.lo < yr.hi)) throw std::invalid_argument("LinePlot: log y range must be positive");
  } else {
    yr.settle(0.05);
  }

  // Ticks and their labels (positions in the transformed space).
  std::vector<std::pair<double, std::string>> yt;
  if (!y_ticks_.empty()) {
    for (const auto& [v, label] : y_ticks_) yt.emplace_back(ty(v), label);
  } else if (log_y_ && yr.hi - yr.lo >= 1.0) {
    const int step = std::max(1, static_cast<int>(std::ceil((yr.hi - yr.lo) / 8)));
    for (int k = static_cast<int>(std::ceil(yr.lo)); k <= yr.hi; k += step) {
      char buf[16];
      if (k >= -2 && k <= 3) {
        std::snprintf(buf, sizeof buf, "%g", std::pow(10.0, k));
      } else {
        std::snprintf(buf, sizeof buf, "1e%d", k);
      }
      yt.emplace_back(k, buf);
    }
  } else {
    const double lo = log_y_ ? std::pow(10.0, yr.lo) : yr.lo;
    const double hi = log_y_ ? std::pow(10.0, yr.hi) : yr.hi;
    const std::vector<double> t = nice_ticks(lo, hi, 5);
    const double step = t.size() > 1 ? t[1] - t[0] : hi - lo;
    for (double v : t) yt.emplace_back(ty(v), format_tick(v, step));
  }
  const std::vector<double> xt = nice_ticks(xr.lo, xr.hi, std::max(2, width_ / (90 * s)));
  const double xstep = xt.size() > 1 ? xt[1] - xt[0] : xr.hi - xr.lo;

  // Margins from the text around the plot rectangle.
  int ytick_w = 0;
  for (const auto& [v, label] : yt) ytick_w = std::max(ytick_w, text_width(label, s));
  const int line_h = kLineHeight * s;
  const int left = 6 * s + (y_label_.empty() ? 0 : line_h + 4 * s) + ytick_w + 6 * s;
  const int right = 12 * s;
  const int top = title_.empty() ? 8 * s : line_h + 10 * s;
  const int bottom = line_h + 8 * s + (x_label_.empty() ? 0 : line_h + 4 * s);
  const int pw = width_ - left - right, ph = height_ - top - bottom;
  if (pw < 20 || ph < 20) throw std::invalid_argument("LinePlot: too small for its labels");

  const auto px = [&](double x) { return left + (x - xr.lo) / (xr.hi - xr.lo) * pw; };
  const auto py = [&](double t) { return top + ph - (t - yr.lo) / (yr.hi - yr.lo) * ph; };

  Canvas c(width_, height_, colours::kWhite);

  // Grid.
  for (double x : xt) c.line({px(x), double(top)}, {px(x), double(top + ph)}, kGridColour);
  for (const auto& [t, label] : yt) {
    if (t >= yr.lo && t <= yr.hi) c.line({double(left), py(t)}, {double(left + pw), py(t)}, kGridColour);
  }

  c.clip(left, top, pw, ph);
  // Bands: one polygon per run of finite samples (upper edge, then lower back).
  for (const Band& b : bands_) {
    std::vector<Point> upper, lower;
    const auto flush = [&] {
      if (upper.size() >= 2) {
        std::vector<Point> poly(upper);
        poly.insert(poly.end(), lower.rbegin(), lower.rend());
        c.fill_polygon(poly, b.colour, b.alpha);
      }
      upper.clear();
      lower.clear();
    };
    for (std::size_t i = 0; i < b.xs.size(); ++i) {
      const double lo = ty(b.lo[i]), hi = ty(b.hi[i]);
      if (!std::isfinite(b.xs[i]) || !std::isfinite(lo) || !std::isfinite(hi)) {
        flush();
        continue;
      }
      upper.push_back({px(b.xs[i]), py(hi)});
      lower.push_back({px(b.xs[i]), py(lo)});
    }
    flush();
  }
  // Reference lines.
  for (const HLine& h : hlines_) {
    const double y = py(ty(h.y));
    c.polyline({{double(left), y}, {double(left + pw), y}}, h.colour, s, 6.0 * s);
  }
  // Series: polylines broken at non-finite samples.
  for (const Series& se : series_) {
    std::vector<Point> run;
    const auto flush = [&] {
      c.polyline(run, se.colour, se.thickness * s);
      if (run.size() == 1) c.line(run[0], run[0], se.colour, se.thickness * s + 1);
      run.clear();
    };
    for (std::size_t i = 0; i < se.xs.size(); ++i) {
      const double t = ty(se.ys[i]);
      if (!std::isfinite(se.xs[i]) || !std::isfinite(t)) {
        flush();
        continue;
      }
      const Point p{px(se.xs[i]), py(t)};
      if (se.stepped && !run.empty()) run.push_back({p.x, run.back().y});
      run.push_back(p);
    }
    flush();
  }
  c.unclip();

  // Frame, ticks, tick labels.
  c.rect(left, top, pw + 1, ph + 1, colours::kBlack, 1);
  for (double x : xt) {
    const int xi = static_cast<int>(std::lround(px(x)));
    c.fill_rect(xi, top + ph, 1, 4 * s, colours::kBlack);
    const std::string label = format_tick(x, xstep);
    c.text(xi - text_width(label, s) / 2, top + ph + 6 * s, label, colours::kBlack, s);
  }
  for (const auto& [t, label] : yt) {
    if (t < yr.lo || t > yr.hi) continue;
    const int yi = static_cast<int>(std::lround(py(t)));
    c.fill_rect(left - 4 * s, yi, 4 * s, 1, colours::kBlack);
    c.text(left - 6 * s - text_width(label, s), yi - 4 * s, label, colours::kBlack, s);
  }
  // Reference-line labels just above their line at the left end (the
  // legend sits top-right).
  for (const HLine& h : hlines_) {
    if (h.label.empty()) continue;
    const double y = py(ty(h.y));
    if (!(y >= top && y <= top + ph)) continue;
    c.text(left + 4 * s, static_cast<int>(y) - 10 * s, h.label, h.colour, s);
  }
  // Title and axis labels.
  if (!title_.empty()) {
    c.text((width_ - text_width(title_, s)) / 2, 5 * s, title_, colours::kBlack, s);
  }
  if (!x_label_.empty()) {
    c.text(left + (pw - text_width(x_label_, s)) / 2, height_ - line_h - 2 * s, x_label_,
           colours::kBlack, s);
  }
  if (!y_label_.empty()) {
    c.text_vertical(4 * s, top + (ph - text_width(y_label_, s)) / 2, y_label_, colours::kBlack, s);
  }

  // Legend: named series and bands, top-right inside the plot.
  if (legend_) {
    struct Entry {
      std::string name;
      Colour colour;
      bool swatch;  // filled square (band) or line (series)
    };
    std::vector<Entry> entries;
    for (const Series& se : series_) {
      if (!se.name.empty()) entries.push_back({se.name, se.colour, false});
    }
    for (const Band& b : bands_) {
      if (!b.name.empty()) entries.push_back({b.name, b.colour, true});
    }
    if (!entries.empty()) {
      int name_w = 0;
      for (const Entry& e : entries) name_w = std::max(name_w, text_width(e.name, s));
      const int key_w = 16 * s, pad = 4 * s;
      const int box_w = pad + key_w + pad + name_w + pad;
      const int box_h = pad + static_cast<int>(entries.size()) * line_h + pad - 2 * s;
      const int bx = left + pw - box_w - 4 * s, by = top + 4 * s;
      c.fill_rect(bx, by, box_w, box_h, colours::kWhite, 0.85f);
      c.rect(bx, by, box_w, box_h, colours::kLightGrey, 1);
      for (std::size_t i = 0; i < entries.size(); ++i) {
        const int ey = by + pad + static_cast<int>(i) * line_h;
        if (entries[i].swatch) {
          c.fill_rect(bx + pad, ey, key_w, 8 * s, entries[i].colour, 0.5f);
        } else {
          c.line({double(bx + pad), ey + 4.0 * s}, {double(bx + pad + key_w), ey + 4.0 * s},
                 entries[i].colour, 2.0 * s);
        }
        c.text(bx + pad + key_w + pad, ey, entries[i].name, colours::kBlack, s);
      }
    }
  }
  return c;
}

void LinePlot::save_png(const std::filesystem::path& path) const { render().save_png(path); }

}  // namespace clap::viz
