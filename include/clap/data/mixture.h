// A training mixture: a folder of links to the episodes of several corpora,
// each corpus linked as many times as it should weigh. The trainer reads a
// flat folder, so a mixture costs no copy and the corpora stay where they
// were recorded. mixture.json beside the links says what went in.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace clap::data {

// Episode files (*.h5, *.hdf5) anywhere under `dir`, raw/ folders left out
// (their disassemblies train nothing), sorted. Links count as the files they
// point to.
std::vector<std::filesystem::path> episodes_under(const std::filesystem::path& dir);

// "a/b/c.hdf5" -> "a_b_c.hdf5": one flat, unique name per file under a root.
// Lexical, so that a corpus of links (two names for one take, to weigh it)
// keeps its names, where fs::relative would resolve them to one target.
std::string flat_name(const std::filesystem::path& file, const std::filesystem::path& root);

struct MixSource {
  std::filesystem::path dir;
  int links = 1;       // how many links each of its episodes gets (>= 1)
  std::string prefix;  // begins every link's name, to keep same-named files of two sources apart
  // Links named prefix + k + "_" + flat name (k = 0..links-1); otherwise
  // prefix + flat name, which needs links == 1.
  bool numbered = false;
};

struct MixCount {
  std::filesystem::path dir;
  int episodes = 0;  // linked, after the exclusions
  int excluded = 0;
  int links = 0;     // made for this source
};

// Empties `out` and fills it with links to every episode of each source
// (absolute targets), leaving out those whose path relative to their source
// matches one of the `exclude` globs (fnmatch), and writes out/mixture.json
// (the sources, their links, the globs and the counts). Returns the count per
// source.
// Throws std::invalid_argument for a missing source folder, links < 1, or an
// unnumbered source with links > 1; throws std::runtime_error rather than
// empty an `out` that holds anything but links and mixture.json, so that a
// recorded corpus is never deleted by a mistyped path.
std::vector<MixCount> link_mixture(const std::vector<MixSource>& sources, const std::vector<std::string>& exclude,
                                   const std::filesystem::path& out);

}  // namespace clap::data
