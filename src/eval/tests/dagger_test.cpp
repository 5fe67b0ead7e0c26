#include "clap/eval/dagger.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

namespace clap::eval {
namespace {

namespace fs = std::filesystem;

void touch(const fs::path& file) {
  fs::create_directories(file.parent_path());
  std::ofstream(file) << "episode";
}

int files_linking_to(const fs::path& dir, const fs::path& target) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (fs::is_symlink(e.path()) && fs::read_symlink(e.path()) == fs::absolute(target)) ++n;
  return n;
}

// The links of a training folder (beside them, mixture.json says what went in).
long links_in(const fs::path& dir) {
  return std::count_if(fs::directory_iterator(dir), fs::directory_iterator(),
                       [](const fs::directory_entry& e) { return e.is_symlink(); });
}

class LinkTrainingData : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("clap-dagger-links-" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
};

TEST_F(LinkTrainingData, CountsEachTakeoverAsOftenAsAskedAndEachBaseEpisodeOnce) {
  touch(root_ / "base/P1/a.hdf5");
  touch(root_ / "base/P2/a.hdf5");  // the same name in another folder is another episode
  touch(root_ / "base/P1/raw/disassembly.hdf5");  // trains nothing
  touch(root_ / "base/P1/notes.txt");
  touch(root_ / "r1/P1-place/take.hdf5");
  touch(root_ / "r2/P1-place/take.hdf5");  // a later round's take of the same name
  const int made = link_training_data(root_ / "base", {root_ / "r1/P1-place", root_ / "r2/P1-place"}, 3,
                                      root_ / "data");
  EXPECT_EQ(made, 2 + 2 * 3);
  EXPECT_EQ(files_linking_to(root_ / "data", root_ / "base/P1/a.hdf5"), 1);
  EXPECT_EQ(files_linking_to(root_ / "data", root_ / "base/P2/a.hdf5"), 1);
  EXPECT_EQ(files_linking_to(root_ / "data", root_ / "base/P1/raw/disassembly.hdf5"), 0);
  EXPECT_EQ(files_linking_to(root_ / "data", root_ / "r1/P1-place/take.hdf5"), 3);
  EXPECT_EQ(files_linking_to(root_ / "data", root_ / "r2/P1-place/take.hdf5"), 3);
}

TEST_F(LinkTrainingData, KeepsABaseCorpusOfLinksWeighedAsItWas) {
  // An earlier round's training folder as the base: one take linked under two names.
  touch(root_ / "takes/t.hdf5");
  fs::create_directories(root_ / "base");
  fs::create_symlink(root_ / "takes/t.hdf5", root_ / "base/a-t.hdf5");
  fs::create_symlink(root_ / "takes/t.hdf5", root_ / "base/b-t.hdf5");
  EXPECT_EQ(link_training_data(root_ / "base", {}, 2, root_ / "data"), 2);
  EXPECT_EQ(links_in(root_ / "data"), 2);
}

TEST_F(LinkTrainingData, StartsAfreshEachTime) {
  touch(root_ / "base/a.hdf5");
  touch(root_ / "takes/t.hdf5");
  link_training_data(root_ / "base", {root_ / "takes"}, 2, root_ / "data");
  fs::remove(root_ / "takes/t.hdf5");
  EXPECT_EQ(link_training_data(root_ / "base", {root_ / "takes"}, 2, root_ / "data"), 1);
  EXPECT_EQ(links_in(root_ / "data"), 1);
}

TEST_F(LinkTrainingData, RefusesAMissingFolderOrNoLinks) {
  touch(root_ / "base/a.hdf5");
  EXPECT_THROW(link_training_data(root_ / "nowhere", {}, 2, root_ / "data"), std::invalid_argument);
  EXPECT_THROW(link_training_data(root_ / "base", {root_ / "nowhere"}, 2, root_ / "data"), std::invalid_argument);
  EXPECT_THROW(link_training_data(root_ / "base", {}, 0, root_ / "data"), std::invalid_argument);
}

TEST(DaggerPreset, NamesTheClosestPresetForATypo) {
  EXPECT_EQ(dagger_preset("round").place_takeovers, 150);
  try {
    dagger_preset("rond");
    FAIL() << "an unknown preset was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'round'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace clap::eval
