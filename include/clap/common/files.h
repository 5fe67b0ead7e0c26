// Small file helpers shared by every writer of results, datasets and
// checkpoints.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

namespace clap {

// Writes `path` atomically: `write` fills a temporary file beside it, which
// is then fsync'ed and renamed over `path`. A crash or kill at any point
// leaves either the old file or the new one, never a partial file.
// Throws std::runtime_error naming the file on failure.
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& tmp)>& write);

// Convenience: atomically write a string.
void write_text_atomically(const std::filesystem::path& path, const std::string& text);

std::string read_text(const std::filesystem::path& path);

}  // namespace clap
