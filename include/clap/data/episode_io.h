// Episodes on disk: one HDF5 file per episode in the ALOHA/ACT layout
// (/observations/qpos, /observations/images/<cam>, /action) so h5py and
// openpi's ALOHA converter read it, plus CLAP's fields:
//   /observations/suction_command, /observations/contact_regime, /observations/u,
//   /observations/time_s, /pressure/{t_us,voltage,regime}
// and attributes for EpisodeMeta. /action is (T, 7): six absolute next-joint
// targets and the executed suction code.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

#include "clap/data/episode.h"

namespace clap::data {

// A file that is not a valid episode; the message names the file and the problem.
struct EpisodeFormatError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Written atomically (temporary file, then rename): a kill never leaves a
// file that loads as an episode.
void write_episode(const std::filesystem::path& path, const Episode& episode);

// Validates shapes, dtypes and lengths; throws EpisodeFormatError.
Episode read_episode(const std::filesystem::path& path);

// What to load: analyses that need no pixels skip the images (their shapes
// are still validated).
struct ReadOptions {
  bool images = true;
};
Episode read_episode(const std::filesystem::path& path, const ReadOptions& options);

// Metadata and length only (no images), for listing and statistics.
EpisodeMeta read_episode_meta(const std::filesystem::path& path, std::size_t* length = nullptr);

}  // namespace clap::data
