// A dataset is a folder of episode files plus manifest.json, which lists each
// episode with what it is (task, direction, segment), its frame count and the
// SHA-256 of its bytes, so a copy can be checked before hours of training.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "clap/data/episode.h"

namespace clap::data {

// SHA-256 (FIPS 180-4) as 64 lowercase hex digits.
std::string sha256_hex(std::string_view bytes);
// Of a file's contents, streamed. Throws std::runtime_error naming the file.
std::string sha256_file(const std::filesystem::path& path);

struct ManifestEntry {
  std::string file;        // relative to the dataset folder
  std::string task;
  Direction direction = Direction::kForward;
  SegmentKind segment = SegmentKind::kFull;
  ContactPlacement placement = ContactPlacement::kCentred;
  std::string colours;
  bool reversed = false;
  std::uint64_t seed = 0;
  std::size_t frames = 0;
  std::string sha256;
};

struct Manifest {
  std::vector<ManifestEntry> episodes;
};

// Episode files of a folder: *.hdf5, sorted by name; temporaries of unfinished
// writes (names starting with '.') are not episodes.
std::vector<std::filesystem::path> list_episode_files(const std::filesystem::path& dir);

// Reads every episode's metadata and hashes it. Throws EpisodeFormatError on a
// file that is not an episode.
Manifest build_manifest(const std::filesystem::path& dir);
void write_manifest(const std::filesystem::path& dir, const Manifest& manifest);  // atomically
// Throws std::runtime_error naming the file and the field when malformed.
Manifest read_manifest(const std::filesystem::path& dir);

struct VerifyReport {
  std::size_t checked = 0;            // episodes loaded completely
  std::vector<std::string> problems;  // one line each: file and what is wrong
  bool ok() const { return problems.empty(); }
};

// Every file listed loads completely (read_episode) and matches its entry
// (hash, frames, task, direction, segment); files on disk not in the manifest
// and entries without a file are problems too.
VerifyReport verify_dataset(const std::filesystem::path& dir);

std::string to_string(Direction d);      // "forward" / "reverse"
std::string to_string(SegmentKind s);    // "full" / "pick" / "place"
std::string to_string(ContactPlacement p);  // "centred" / "off_centre"

}  // namespace clap::data
