// SHA-256 against the FIPS 180-4 examples; a manifest catches every kind of
// damage a copied dataset can suffer.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "clap/data/episode_io.h"
#include "clap/data/manifest.h"
#include "test_episodes.h"

namespace clap::data {
namespace {
namespace fs = std::filesystem;

TEST(Sha256, MatchesTheStandardVectors) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

bool mentions(const VerifyReport& r, const std::string& a, const std::string& b) {
  return std::any_of(r.problems.begin(), r.problems.end(), [&](const std::string& p) {
    return p.find(a) != std::string::npos && p.find(b) != std::string::npos;
  });
}

TEST(Manifest, VerifyFindsEveryKindOfDamage) {
  const fs::path dir = fs::temp_directory_path() / ("clap_manifest_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  for (int i = 0; i < 3; ++i) {
    Episode e = testing::make_episode(10 + i, 8, 8);
    e.meta.seed = std::uint64_t(i);
    write_episode(dir / ("episode_" + std::to_string(i) + ".hdf5"), e);
  }
  write_manifest(dir, build_manifest(dir));
  const Manifest m = read_manifest(dir);
  ASSERT_EQ(m.episodes.size(), 3u);
  EXPECT_EQ(m.episodes[2].frames, 12u);
  EXPECT_EQ(m.episodes[1].task, "P2");
  EXPECT_EQ(m.episodes[1].segment, SegmentKind::kPlace);
  EXPECT_EQ(m.episodes[0].sha256, sha256_file(dir / "episode_0.hdf5"));
  VerifyReport ok = verify_dataset(dir);
  EXPECT_TRUE(ok.ok()) << ok.problems.front();
  EXPECT_EQ(ok.checked, 3u);

  {  // one byte flipped near the end (inside the data) of episode 1
    std::fstream f(dir / "episode_1.hdf5", std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(-100, std::ios::end);
    char c;
    f.get(c);
    f.seekp(-100, std::ios::end);
    f.put(char(c ^ 0x5A));
  }
  fs::resize_file(dir / "episode_2.hdf5", fs::file_size(dir / "episode_2.hdf5") / 2);
  std::ofstream(dir / "stray.hdf5") << "x";
  const VerifyReport bad = verify_dataset(dir);
  EXPECT_FALSE(bad.ok());
  EXPECT_TRUE(mentions(bad, "episode_1.hdf5", "sha256"));
  EXPECT_TRUE(mentions(bad, "episode_2.hdf5", "sha256"));
  EXPECT_TRUE(mentions(bad, "episode_2.hdf5", "truncated"));
  EXPECT_TRUE(mentions(bad, "stray.hdf5", "not in the manifest"));
  fs::remove(dir / "episode_0.hdf5");
  EXPECT_TRUE(mentions(verify_dataset(dir), "episode_0.hdf5", "missing"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace clap::data
