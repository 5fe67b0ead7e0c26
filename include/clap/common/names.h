// Suggestions for mistyped names (presets, variants, tasks): every "unknown
// X, did you mean Y?" message in CLAP uses this one function.
#pragma once

#include <string>
#include <vector>

namespace clap {

// The candidate with the smallest edit (Levenshtein) distance to `name`;
// the first of equals; empty if there are no candidates.
std::string closest_name(const std::string& name, const std::vector<std::string>& candidates);

}  // namespace clap
