#include "clap/data/mixture.h"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

namespace clap::data {
namespace {

namespace fs = std::filesystem;

void touch(const fs::path& file) {
  fs::create_directories(file.parent_path());
  std::ofstream(file) << "episode";
}

int links_to(const fs::path& dir, const fs::path& target) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (fs::is_symlink(e.path()) && fs::read_symlink(e.path()) == fs::absolute(target)) ++n;
  return n;
}

class Mixture : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("clap-mixture-" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(root_);
    touch(root_ / "demos/P1_a.hdf5");
    touch(root_ / "demos/P4_recovery_0000.hdf5");
    touch(root_ / "demos/raw/P1_a.hdf5");  // a disassembly: trains nothing
    touch(root_ / "demos/notes.txt");
    touch(root_ / "patches/P1/p.hdf5");
    touch(root_ / "patches/P2/p.hdf5");  // the same name in another folder is another episode
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
};

TEST_F(Mixture, LinksEachSourceAsOftenAsAskedAndLeavesOutTheExcluded) {
  const auto counts = link_mixture({{root_ / "demos", 1, "s0_", false}, {root_ / "patches", 3, "s1_", true}},
                                   {"P4_recovery_*"}, root_ / "mix");
  ASSERT_EQ(counts.size(), 2u);
  EXPECT_EQ(counts[0].episodes, 1);
  EXPECT_EQ(counts[0].excluded, 1);
  EXPECT_EQ(counts[0].links, 1);
  EXPECT_EQ(counts[1].episodes, 2);
  EXPECT_EQ(counts[1].links, 6);
  EXPECT_EQ(links_to(root_ / "mix", root_ / "demos/P1_a.hdf5"), 1);
  EXPECT_EQ(links_to(root_ / "mix", root_ / "demos/P4_recovery_0000.hdf5"), 0);
  EXPECT_EQ(links_to(root_ / "mix", root_ / "demos/raw/P1_a.hdf5"), 0);
  EXPECT_EQ(links_to(root_ / "mix", root_ / "patches/P1/p.hdf5"), 3);
  EXPECT_EQ(links_to(root_ / "mix", root_ / "patches/P2/p.hdf5"), 3);
  EXPECT_TRUE(fs::is_symlink(root_ / "mix/s1_2_P2_p.hdf5"));
  std::ifstream in(root_ / "mix/mixture.json");
  const auto record = nlohmann::json::parse(in);
  EXPECT_EQ(record["sources"][1]["links"], 3);
  EXPECT_EQ(record["sources"][0]["excluded"], 1);
  EXPECT_EQ(record["exclude"][0], "P4_recovery_*");
}

TEST_F(Mixture, ReplacesAnEarlierMixtureButNeverEmptiesARecordedCorpus) {
  link_mixture({{root_ / "patches", 2, "s0_", true}}, {}, root_ / "mix");
  EXPECT_EQ(link_mixture({{root_ / "demos", 1, "s0_", false}}, {}, root_ / "mix")[0].links, 2);
  EXPECT_EQ(std::distance(fs::directory_iterator(root_ / "mix"), fs::directory_iterator()), 3);  // + mixture.json
  EXPECT_THROW(link_mixture({{root_ / "patches", 1, "s0_", false}}, {}, root_ / "demos"), std::runtime_error);
  EXPECT_TRUE(fs::exists(root_ / "demos/P1_a.hdf5"));
}

TEST_F(Mixture, RefusesAMissingFolderNoLinksAndCollidingNames) {
  EXPECT_THROW(link_mixture({{root_ / "nowhere", 1, "s0_", false}}, {}, root_ / "mix"), std::invalid_argument);
  EXPECT_THROW(link_mixture({{root_ / "demos", 0, "s0_", true}}, {}, root_ / "mix"), std::invalid_argument);
  EXPECT_THROW(link_mixture({{root_ / "demos", 2, "s0_", false}}, {}, root_ / "mix"), std::invalid_argument);
  EXPECT_THROW(link_mixture({{root_ / "demos", 1, "", false}, {root_ / "demos", 1, "", false}}, {}, root_ / "mix"),
               std::invalid_argument);
}

}  // namespace
}  // namespace clap::data
