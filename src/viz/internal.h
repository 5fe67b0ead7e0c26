// Helpers shared by clap_viz's sources; not part of its contract.
#pragma once

#include <string>

#include "clap/robot/robot.h"

namespace clap::viz::detail {

// Throws std::invalid_argument (prefixed with `what`) unless the image is
// non-empty and holds exactly width * height * 3 bytes.
void check_image(const robot::Image& image, const std::string& what);

}  // namespace clap::viz::detail
