#include "clap/data/mixture.h"

#include <fnmatch.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "clap/common/files.h"

namespace clap::data {
namespace fs = std::filesystem;

namespace {

constexpr const char* kMixtureFile = "mixture.json";

bool is_episode_file(const fs::path& p) {
  const auto ext = p.extension();
  return ext == ".h5" || ext == ".hdf5";
}

bool excluded(const std::string& relative, const std::vector<std::string>& globs) {
  return std::any_of(globs.begin(), globs.end(),
                     [&](const std::string& g) { return fnmatch(g.c_str(), relative.c_str(), 0) == 0; });
}

// A folder this function may empty: missing, or holding only links and the
// mixture's own record.
void check_replaceable(const fs::path& out) {
  if (!fs::exists(out)) return;
  if (!fs::is_directory(out)) throw std::runtime_error(out.string() + " exists and is not a folder");
  for (const auto& e : fs::directory_iterator(out))
    if (!e.is_symlink() && e.path().filename() != kMixtureFile)
      throw std::runtime_error("refusing to empty " + out.string() + ": it holds " + e.path().filename().string() +
                               ", which is not a link (a mixture folder holds only links)");
}

}  // namespace

std::vector<fs::path> episodes_under(const fs::path& dir) {
  std::vector<fs::path> files;
  for (auto it = fs::recursive_directory_iterator(dir); it != fs::recursive_directory_iterator(); ++it) {
    if (it->is_directory() && it->path().filename() == "raw") {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file() && is_episode_file(it->path())) files.push_back(it->path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::string flat_name(const fs::path& file, const fs::path& root) {
  std::string s = file.lexically_relative(root).generic_string();
  std::replace(s.begin(), s.end(), '/', '_');
  return s;
}

std::vector<MixCount> link_mixture(const std::vector<MixSource>& sources, const std::vector<std::string>& exclude,
                                   const fs::path& out) {
  for (const MixSource& s : sources) {
    if (s.links < 1) throw std::invalid_argument("links must be >= 1 (" + s.dir.string() + ")");
    if (!s.numbered && s.links > 1)
      throw std::invalid_argument("an unnumbered source is linked once (" + s.dir.string() + ")");
    if (!fs::is_directory(s.dir)) throw std::invalid_argument("'" + s.dir.string() + "' is not a folder");
  }
  check_replaceable(out);
  fs::remove_all(out);
  fs::create_directories(out);
  std::vector<MixCount> counts;
  nlohmann::json record = {{"exclude", exclude}, {"sources", nlohmann::json::array()}};
  for (const MixSource& s : sources) {
    MixCount c{s.dir};
    for (const fs::path& f : episodes_under(s.dir)) {
      if (excluded(f.lexically_relative(s.dir).generic_string(), exclude)) {
        ++c.excluded;
        continue;
      }
      const std::string name = flat_name(f, s.dir);
      ++c.episodes;
      for (int k = 0; k < s.links; ++k) {
        const std::string link = s.prefix + (s.numbered ? std::to_string(k) + "_" : "") + name;
        if (fs::exists(fs::symlink_status(out / link)))
          throw std::invalid_argument("two sources give the link name " + link + "; give them distinct prefixes");
        fs::create_symlink(fs::absolute(f), out / link);
        ++c.links;
      }
    }
    record["sources"].push_back({{"dir", fs::absolute(s.dir).lexically_normal().string()},
                                 {"links", s.links},
                                 {"episodes", c.episodes},
                                 {"excluded", c.excluded}});
    counts.push_back(c);
  }
  write_text_atomically(out / kMixtureFile, record.dump(2) + "\n");
  return counts;
}

}  // namespace clap::data
