#include "clap/data/figures.h"

#include <algorithm>

#include "clap/viz/plot.h"

namespace clap::data {

void save_dwell_figure(const std::filesystem::path& png, const DwellGroup& forward,
                       const DwellGroup& reverse, double radius_m) {
  viz::LinePlot plot(900, 480);
  plot.title("Distance from the release pose before release (Fig. 5b)")
      .x_label("time before release (s)")
      .y_label("distance (mm)");
  auto mm = [](std::vector<double> v) {
    for (double& x : v) x *= 1000.0;
    return v;
  };
  double ymax = 1000 * radius_m * 2;
  for (const DwellGroup* g : {&forward, &reverse}) {
    for (double v : g->curve_q75_m) ymax = std::max(ymax, 1000 * v);
  }
  // The forward median dwell, shaded from release back (Fig. 5b's shading).
  if (forward.dwell_all.count > 0 && forward.dwell_all.median > 0) {
    const double d = forward.dwell_all.median;
    plot.add_band({0.0, d}, {0.0, 0.0}, {ymax, ymax}, viz::colours::kLightGrey, 0.6f,
                  "forward median dwell");
  }
  const viz::Colour colour[2] = {viz::colours::kRed, viz::colours::kBlue};
  int i = 0;
  for (const DwellGroup* g : {&forward, &reverse}) {
    if (!g->curve_t_s.empty()) {
      plot.add_band(g->curve_t_s, mm(g->curve_q25_m), mm(g->curve_q75_m), colour[i], 0.25f);
      plot.add_series(g->label + " median (n=" + std::to_string(g->dwell_all.count) + ")", g->curve_t_s,
                      mm(g->curve_median_m), colour[i]);
    }
    ++i;
  }
  plot.add_hline(1000 * radius_m, std::to_string(int(1000 * radius_m + 0.5)) + " mm ball");
  plot.y_range(0.0, ymax);
  plot.save_png(png);
}

}  // namespace clap::data
