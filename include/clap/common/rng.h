// Seeded randomness. Every random choice in CLAP draws from an Rng made here,
// so an experiment is reproduced by its seed alone.
#pragma once

#include <cstdint>
#include <random>
#include <string_view>

namespace clap {

using Rng = std::mt19937_64;

// A stream seed derived from a root seed and a purpose name (e.g. "scene",
// "operator", "seal-failure"), so that adding a new random consumer does not
// shift the draws of existing ones. splitmix64 over FNV-1a of the name.
constexpr std::uint64_t derive_seed(std::uint64_t root, std::string_view stream) {
  std::uint64_t h = 1469598103934665603ull;
  for (char c : stream) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ull;
  }
  std::uint64_t z = root + 0x9E3779B97F4A7C15ull + h;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

inline Rng make_rng(std::uint64_t root, std::string_view stream) {
  return Rng(derive_seed(root, stream));
}

}  // namespace clap
