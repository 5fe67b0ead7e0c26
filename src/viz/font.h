// The embedded bitmap font's pixels (internal to clap_viz).
#pragma once

#include "clap/viz/canvas.h"

namespace clap::viz::detail {

// Whether glyph `c` has ink at (column, row), 0 <= column < 5, 0 <= row < 8.
// Characters outside printable ASCII read as '?'.
bool glyph_ink(char c, int column, int row);

}  // namespace clap::viz::detail
