// Frame annotations for videos: drawn with the Canvas so labels look the
// same in figures and videos.
#include "clap/viz/overlay.h"

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "internal.h"

namespace clap::viz {

Colour regime_colour(ContactRegime regime) {
  switch (regime) {
    case ContactRegime::kSealed: return colours::kGreen;
    case ContactRegime::kLeaking: return colours::kOrange;
    case ContactRegime::kOpen: return Colour{200, 200, 200};
    case ContactRegime::kUnknown: return Colour{110, 110, 110};
  }
  return Colour{110, 110, 110};
}

void draw_label(robot::Image& frame, int x, int y, std::string_view text, Colour text_colour,
                Colour box, float alpha, int scale) {
  scale = std::max(1, scale);
  Canvas c(std::move(frame));
  const int pad = 2 * scale;
  const int w = text_width(text, scale) + 2 * pad;
  const int h = text_height(text, scale) - 2 * scale + 2 * pad;  // no gap under the last line
  c.fill_rect(x, y, w, h, box, alpha);
  c.text(x + pad, y + pad, text, text_colour, scale);
  frame = c.take();
}

void overlay_regime(robot::Image& frame, double time_s, ContactRegime regime, int scale) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "t=%.1fs %s", time_s, std::string(to_string(regime)).c_str());
  draw_label(frame, scale, scale, buf, regime_colour(regime), colours::kBlack, 0.6f, scale);
}

robot::Image side_by_side(const robot::Image& left, const robot::Image& right, int gap,
                          Colour fill) {
  detail::check_image(left, "side_by_side (left)");
  detail::check_image(right, "side_by_side (right)");
  gap = std::max(0, gap);
  Canvas c(left.width + gap + right.width, std::max(left.height, right.height), fill);
  c.blit(left, 0, 0);
  c.blit(right, left.width + gap, 0);
  return c.take();
}

robot::Image upscale(const robot::Image& image, int factor) {
  detail::check_image(image, "upscale");
  if (factor < 1) throw std::invalid_argument("upscale: factor " + std::to_string(factor) + " < 1");
  robot::Image out{image.width * factor, image.height * factor, {}};
  out.rgb.resize(static_cast<std::size_t>(out.width) * out.height * 3);
  for (int y = 0; y < out.height; ++y) {
    const std::uint8_t* src_row = &image.rgb[static_cast<std::size_t>(y / factor) * image.width * 3];
    std::uint8_t* dst = &out.rgb[static_cast<std::size_t>(y) * out.width * 3];
    for (int x = 0; x < out.width; ++x) {
      const std::uint8_t* p = src_row + (x / factor) * 3;
      dst[3 * x] = p[0];
      dst[3 * x + 1] = p[1];
      dst[3 * x + 2] = p[2];
    }
  }
  return out;
}

}  // namespace clap::viz
