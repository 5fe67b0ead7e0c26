// Annotating camera frames for videos a person watches: label boxes, the
// pressure regime with the time, side-by-side composition (head | wrist) and
// nearest-neighbour upscaling of the 96 px policy frames.
#pragma once

#include <string_view>

#include "clap/common/types.h"
#include "clap/robot/robot.h"
#include "clap/viz/canvas.h"

namespace clap::viz {

// The regime's display colour: sealed green, leaking orange, open grey,
// unknown (missing or stale reading) dark grey: never green.
Colour regime_colour(ContactRegime regime);

// Draws `text` in a box (background `box` blended at `alpha`, 2*scale px
// padding) with its top-left corner at (x, y), clipped to the frame.
void draw_label(robot::Image& frame, int x, int y, std::string_view text, Colour text_colour,
                Colour box = colours::kBlack, float alpha = 0.6f, int scale = 1);

// "t=3.2s sealed" in the top-left corner, coloured by regime_colour.
void overlay_regime(robot::Image& frame, double time_s, ContactRegime regime, int scale = 1);

// left | gap | right, both top-aligned; the shorter one is padded with `fill`.
robot::Image side_by_side(const robot::Image& left, const robot::Image& right, int gap = 0,
                          Colour fill = colours::kBlack);

// Each pixel repeated factor x factor times (factor >= 1).
robot::Image upscale(const robot::Image& image, int factor);

}  // namespace clap::viz
