// Figures of the data analyses, drawn with the viz kit (clap/viz/plot.h).
#pragma once

#include <filesystem>

#include "clap/data/analysis.h"

namespace clap::data {

// Fig. 5b: distance from the release pose (mm) against time before release
// (s), median and inter-quartile band for forward and reverse placements,
// the ball radius as a reference line and the forward median dwell shaded.
// Throws std::runtime_error naming the file if it cannot be written.
void save_dwell_figure(const std::filesystem::path& png, const DwellGroup& forward,
                       const DwellGroup& reverse, double radius_m);

}  // namespace clap::data
