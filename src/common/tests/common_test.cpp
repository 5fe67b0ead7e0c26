#include <gtest/gtest.h>

#include <filesystem>

#include "clap/common/files.h"
#include "clap/common/rng.h"
#include "clap/common/types.h"

namespace clap {
namespace {

TEST(Regime, Eq1BoundariesAreHalfOpen) {
  const clap_thresholds t = clap_default_thresholds();
  EXPECT_EQ(clap_classify_uv(9999, &t), CLAP_REGIME_SEALED);
  EXPECT_EQ(clap_classify_uv(10000, &t), CLAP_REGIME_LEAKING);
  EXPECT_EQ(clap_classify_uv(219999, &t), CLAP_REGIME_LEAKING);
  EXPECT_EQ(clap_classify_uv(220000, &t), CLAP_REGIME_OPEN);
}

TEST(Regime, UnknownIsNeverHeld) {
  EXPECT_TRUE(is_held(ContactRegime::kSealed));
  EXPECT_FALSE(is_held(ContactRegime::kUnknown));
  EXPECT_FALSE(is_held(ContactRegime::kLeaking));
  EXPECT_EQ(u_from_regime(ContactRegime::kUnknown), 1.0);
  EXPECT_EQ(u_from_regime(ContactRegime::kSealed), 0.0);
  EXPECT_EQ(u_from_command(SuctionCode::kSuck), 0.0);
}

TEST(Rng, StreamsAreIndependentAndReproducible) {
  EXPECT_EQ(derive_seed(7, "scene"), derive_seed(7, "scene"));
  EXPECT_NE(derive_seed(7, "scene"), derive_seed(7, "operator"));
  EXPECT_NE(derive_seed(7, "scene"), derive_seed(8, "scene"));
  auto a = make_rng(1, "x");
  auto b = make_rng(1, "x");
  EXPECT_EQ(a(), b());
}

TEST(Files, AtomicWriteLeavesNoTemporaryOnFailure) {
  const auto dir = std::filesystem::temp_directory_path() / "clap_files_test";
  std::filesystem::remove_all(dir);
  const auto target = dir / "out.txt";
  write_text_atomically(target, "one");
  EXPECT_EQ(read_text(target), "one");
  EXPECT_THROW(write_atomically(target,
                                [](const std::filesystem::path&) {
                                  throw std::runtime_error("killed mid-write");
                                }),
               std::runtime_error);
  EXPECT_EQ(read_text(target), "one");  // old content intact
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir)) (void)e, ++files;
  EXPECT_EQ(files, 1);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace clap
