// Dataset manifests and verification; a small SHA-256 (FIPS 180-4) so that no
// crypto library is needed for a checksum.
#include "clap/data/manifest.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "clap/common/files.h"
#include "clap/data/episode_io.h"

namespace clap::data {
namespace fs = std::filesystem;

// ---------------------------------------------------------------- SHA-256
namespace {

class Sha256 {
 public:
  void update(const std::uint8_t* p, std::size_t n) {
    total_ += n;
    while (n > 0) {
      const std::size_t take = std::min(n, std::size_t(64) - fill_);
      std::copy_n(p, take, block_.begin() + fill_);
      fill_ += take;
      p += take;
      n -= take;
      if (fill_ == 64) {
        compress();
        fill_ = 0;
      }
    }
  }
  std::string hex() {
    const std::uint64_t bits = total_ * 8;
    const std::uint8_t one = 0x80, zero = 0;
    update(&one, 1);
    while (fill_ != 56) update(&zero, 1);
    std::uint8_t len[8];
    for (int i = 0; i < 8; ++i) len[i] = std::uint8_t(bits >> (56 - 8 * i));
    update(len, 8);
    char out[65];
    for (int i = 0; i < 8; ++i) std::snprintf(out + 8 * i, 9, "%08x", h_[i]);
    return std::string(out, 64);
  }

 private:
  std::array<std::uint32_t, 8> h_{0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                  0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  std::array<std::uint8_t, 64> block_{};
  std::size_t fill_ = 0;
  std::uint64_t total_ = 0;

  static std::uint32_t rotr(std::uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }
  void compress() {
    static constexpr std::uint32_t k[64] = {
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
        0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
        0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
        0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
        0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
        0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
        0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};
    std::uint32_t w[64];
    for (int i = 0; i < 16; ++i)
      w[i] = std::uint32_t(block_[4 * i]) << 24 | std::uint32_t(block_[4 * i + 1]) << 16 |
             std::uint32_t(block_[4 * i + 2]) << 8 | std::uint32_t(block_[4 * i + 3]);
    for (int i = 16; i < 64; ++i) {
      const std::uint32_t s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >> 3);
      const std::uint32_t s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >> 10);
      w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    std::uint32_t a = h_[0], b = h_[1], c = h_[2], d = h_[3], e = h_[4], f = h_[5], g = h_[6], h = h_[7];
    for (int i = 0; i < 64; ++i) {
      const std::uint32_t t1 = h + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) + k[i] + w[i];
      const std::uint32_t t2 = (rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
      h = g;
      g = f;
      f = e;
      e = d + t1;
      d = c;
      c = b;
      b = a;
      a = t1 + t2;
    }
    h_[0] += a; h_[1] += b; h_[2] += c; h_[3] += d;
    h_[4] += e; h_[5] += f; h_[6] += g; h_[7] += h;
  }
};

template <typename E>
E parse_enum(const std::string& s, const std::map<std::string, E>& names, const std::string& where) {
  auto it = names.find(s);
  if (it == names.end()) throw std::runtime_error(where + ": unknown value '" + s + "'");
  return it->second;
}

const std::map<std::string, Direction> kDirections{{"forward", Direction::kForward},
                                                   {"reverse", Direction::kReverse}};
const std::map<std::string, SegmentKind> kSegments{
    {"full", SegmentKind::kFull}, {"pick", SegmentKind::kPick}, {"place", SegmentKind::kPlace}};
const std::map<std::string, ContactPlacement> kPlacements{
    {"centred", ContactPlacement::kCentred}, {"off_centre", ContactPlacement::kOffCentre}};

}  // namespace

std::string sha256_hex(std::string_view bytes) {
  Sha256 s;
  s.update(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  return s.hex();
}

std::string sha256_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  Sha256 s;
  std::vector<char> buf(1 << 16);
  while (in) {
    in.read(buf.data(), std::streamsize(buf.size()));
    s.update(reinterpret_cast<const std::uint8_t*>(buf.data()), std::size_t(in.gcount()));
  }
  if (in.bad()) throw std::runtime_error("error reading " + path.string());
  return s.hex();
}

std::string to_string(Direction d) { return d == Direction::kForward ? "forward" : "reverse"; }
std::string to_string(SegmentKind s) {
  switch (s) {
    case SegmentKind::kFull: return "full";
    case SegmentKind::kPick: return "pick";
    case SegmentKind::kPlace: return "place";
  }
  return "full";
}
std::string to_string(ContactPlacement p) {
  return p == ContactPlacement::kCentred ? "centred" : "off_centre";
}

// ---------------------------------------------------------------- manifest

std::vector<fs::path> list_episode_files(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw std::runtime_error(dir.string() + " is not a directory");
  std::vector<fs::path> out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && entry.path().extension() == ".hdf5" && name[0] != '.')
      out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

Manifest build_manifest(const fs::path& dir) {
  Manifest m;
  for (const fs::path& p : list_episode_files(dir)) {
    ManifestEntry e;
    const EpisodeMeta meta = read_episode_meta(p, &e.frames);
    e.file = p.filename().string();
    e.task = meta.task;
    e.direction = meta.direction;
    e.segment = meta.segment;
    e.placement = meta.placement;
    e.colours = meta.colours;
    e.reversed = meta.reversed;
    e.seed = meta.seed;
    e.sha256 = sha256_file(p);
    m.episodes.push_back(std::move(e));
  }
  return m;
}

void write_manifest(const fs::path& dir, const Manifest& manifest) {
  nlohmann::json j;
  j["format"] = "clap-dataset";
  j["version"] = 1;
  std::size_t frames = 0;
  j["episodes"] = nlohmann::json::array();
  for (const ManifestEntry& e : manifest.episodes) {
    frames += e.frames;
    j["episodes"].push_back({{"file", e.file},
                             {"task", e.task},
                             {"direction", to_string(e.direction)},
                             {"segment", to_string(e.segment)},
                             {"placement", to_string(e.placement)},
                             {"colours", e.colours},
                             {"reversed", e.reversed},
                             {"seed", e.seed},
                             {"frames", e.frames},
                             {"sha256", e.sha256}});
  }
  j["total_episodes"] = manifest.episodes.size();
  j["total_frames"] = frames;
  write_text_atomically(dir / "manifest.json", j.dump(2) + "\n");
}

Manifest read_manifest(const fs::path& dir) {
  const fs::path path = dir / "manifest.json";
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_text(path));
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path.string() + ": not valid JSON (" + e.what() + ")");
  }
  if (!j.contains("episodes") || !j["episodes"].is_array())
    throw std::runtime_error(path.string() + ": no 'episodes' array");
  Manifest m;
  std::size_t i = 0;
  for (const auto& je : j["episodes"]) {
    const std::string where = path.string() + ": episodes[" + std::to_string(i++) + "]";
    try {
      ManifestEntry e;
      e.file = je.at("file").get<std::string>();
      e.task = je.at("task").get<std::string>();
      e.direction = parse_enum(je.at("direction").get<std::string>(), kDirections, where + ".direction");
      e.segment = parse_enum(je.at("segment").get<std::string>(), kSegments, where + ".segment");
      e.placement = parse_enum(je.value("placement", std::string("centred")), kPlacements, where + ".placement");
      e.colours = je.value("colours", std::string());
      e.reversed = je.value("reversed", false);
      e.seed = je.value("seed", std::uint64_t(0));
      e.frames = je.at("frames").get<std::size_t>();
      e.sha256 = je.at("sha256").get<std::string>();
      m.episodes.push_back(std::move(e));
    } catch (const nlohmann::json::exception& ex) {
      throw std::runtime_error(where + ": " + ex.what());
    }
  }
  return m;
}

VerifyReport verify_dataset(const fs::path& dir) {
  VerifyReport report;
  Manifest m;
  try {
    m = read_manifest(dir);
  } catch (const std::exception& e) {
    report.problems.push_back(e.what());
    return report;
  }
  std::set<std::string> listed;
  for (const ManifestEntry& e : m.episodes) {
    listed.insert(e.file);
    const fs::path p = dir / e.file;
    if (!fs::exists(p)) {
      report.problems.push_back(e.file + ": listed in the manifest but missing");
      continue;
    }
    const std::string hash = sha256_file(p);
    if (hash != e.sha256) {
      report.problems.push_back(e.file + ": sha256 " + hash + " differs from the manifest's " + e.sha256);
    }
    try {
      const Episode ep = read_episode(p);
      auto differs = [&](const std::string& field, const std::string& disk, const std::string& listed_v) {
        if (disk != listed_v)
          report.problems.push_back(e.file + ": " + field + " is " + disk + ", the manifest says " + listed_v);
      };
      differs("frames", std::to_string(ep.length()), std::to_string(e.frames));
      differs("task", ep.meta.task, e.task);
      differs("direction", to_string(ep.meta.direction), to_string(e.direction));
      differs("segment", to_string(ep.meta.segment), to_string(e.segment));
      ++report.checked;
    } catch (const EpisodeFormatError& ex) {
      report.problems.push_back(ex.what());
    }
  }
  for (const fs::path& p : list_episode_files(dir)) {
    if (!listed.count(p.filename().string()))
      report.problems.push_back(p.filename().string() + ": on disk but not in the manifest");
  }
  return report;
}

}  // namespace clap::data
