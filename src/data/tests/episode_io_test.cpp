// HDF5 episode files: every field survives a round trip, and files that are
// not complete, well-formed episodes are refused with a message that names
// the file and the problem.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "clap/data/episode_io.h"
#include "test_episodes.h"

namespace clap::data {
namespace {
namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("clap_data_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void expect_same(const Episode& a, const Episode& b) {
  EXPECT_EQ(a.meta.task, b.meta.task);
  EXPECT_EQ(a.meta.instruction, b.meta.instruction);
  EXPECT_EQ(a.meta.direction, b.meta.direction);
  EXPECT_EQ(a.meta.segment, b.meta.segment);
  EXPECT_EQ(a.meta.placement, b.meta.placement);
  EXPECT_EQ(a.meta.seed, b.meta.seed);
  EXPECT_EQ(a.meta.colours, b.meta.colours);
  EXPECT_EQ(a.meta.sim, b.meta.sim);
  EXPECT_EQ(a.meta.reversed, b.meta.reversed);
  EXPECT_EQ(a.meta.software_version, b.meta.software_version);
  EXPECT_EQ(a.time_s, b.time_s);
  EXPECT_EQ(a.qpos, b.qpos);
  EXPECT_EQ(a.action_arm, b.action_arm);
  EXPECT_EQ(a.action_suction, b.action_suction);
  EXPECT_EQ(a.suction_command, b.suction_command);
  EXPECT_EQ(a.contact_regime, b.contact_regime);
  EXPECT_EQ(a.u, b.u);
  EXPECT_EQ(a.privileged_state, b.privileged_state);
  EXPECT_EQ(a.pressure.t_us, b.pressure.t_us);
  EXPECT_EQ(a.pressure.voltage_v, b.pressure.voltage_v);
  EXPECT_EQ(a.pressure.regime, b.pressure.regime);
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [cam, seq] : a.images) {
    ASSERT_TRUE(b.images.count(cam)) << cam;
    EXPECT_EQ(seq.width, b.images.at(cam).width);
    EXPECT_EQ(seq.height, b.images.at(cam).height);
    EXPECT_EQ(seq.frames, b.images.at(cam).frames) << cam;
  }
}

// Runs `f`, expecting an EpisodeFormatError whose message holds every `parts`.
template <typename F>
void expect_refused(F&& f, std::initializer_list<std::string> parts) {
  try {
    f();
    ADD_FAILURE() << "no EpisodeFormatError";
  } catch (const EpisodeFormatError& e) {
    const std::string msg = e.what();
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << msg << " lacks " << p;
  }
}

TEST(EpisodeIo, RoundTripKeepsEveryField) {
  const fs::path dir = temp_dir("roundtrip");
  const Episode e = testing::make_episode(17, 5, 4, 10, 2);
  write_episode(dir / "episode_0.hdf5", e);
  const Episode back = read_episode(dir / "episode_0.hdf5");
  expect_same(e, back);
  std::size_t T = 0;
  const EpisodeMeta m = read_episode_meta(dir / "episode_0.hdf5", &T);
  EXPECT_EQ(T, 17u);
  EXPECT_EQ(m.seed, e.meta.seed);
  // Only the finished file is left behind (no temporaries).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  fs::remove_all(dir);
}

// A fovea's zoom travels with the episode; an episode without one reads 0,
// and a zoom no fovea can have is refused by name.
TEST(EpisodeIo, TheFoveasZoomRoundTripsAndIsChecked) {
  const fs::path dir = temp_dir("fovea");
  Episode e = testing::make_episode(6, 8, 6);
  write_episode(dir / "plain.hdf5", e);
  EXPECT_EQ(read_episode_meta(dir / "plain.hdf5").fovea_zoom, 0.0);
  e.meta.fovea_zoom = 4.0;
  e.images["fovea"] = e.images.begin()->second;
  write_episode(dir / "fovea.hdf5", e);
  const Episode back = read_episode(dir / "fovea.hdf5");
  EXPECT_EQ(back.meta.fovea_zoom, 4.0);
  EXPECT_EQ(back.images.at("fovea").frames, e.images.at("fovea").frames);
  e.meta.fovea_zoom = 0.5;
  write_episode(dir / "bad.hdf5", e);
  expect_refused([&] { read_episode(dir / "bad.hdf5"); }, {"fovea_zoom", "0.5"});
  fs::remove_all(dir);
}

TEST(EpisodeIo, AlohaLayoutIsWhereReadersLookForIt) {
  const fs::path dir = temp_dir("layout");
  write_episode(dir / "e.hdf5", testing::make_episode(6, 8, 6));
  hid_t f = H5Fopen((dir / "e.hdf5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  hid_t ds = H5Dopen2(f, "/observations/images/wrist", H5P_DEFAULT);
  ASSERT_GE(ds, 0);
  hid_t sp = H5Dget_space(ds);
  hsize_t dims[4];
  ASSERT_EQ(H5Sget_simple_extent_dims(sp, dims, nullptr), 4);
  EXPECT_EQ(dims[0], 6u);
  EXPECT_EQ(dims[1], 6u);  // H
  EXPECT_EQ(dims[2], 8u);  // W
  EXPECT_EQ(dims[3], 3u);
  hid_t dcpl = H5Dget_create_plist(ds);
  hsize_t chunk[4];
  ASSERT_EQ(H5Pget_chunk(dcpl, 4, chunk), 4);
  EXPECT_EQ(chunk[0], 1u);  // one frame a chunk
  EXPECT_EQ(chunk[1], 6u);
  H5Pclose(dcpl);
  H5Sclose(sp);
  H5Dclose(ds);
  hid_t act = H5Dopen2(f, "/action", H5P_DEFAULT);
  hid_t asp = H5Dget_space(act);
  hsize_t adims[2];
  H5Sget_simple_extent_dims(asp, adims, nullptr);
  EXPECT_EQ(adims[1], 7u);
  H5Sclose(asp);
  H5Dclose(act);
  EXPECT_GT(H5Aexists(f, "sim"), 0);
  H5Fclose(f);
  fs::remove_all(dir);
}

TEST(EpisodeIo, TruncatedFileIsRefused) {
  const fs::path dir = temp_dir("truncated");
  const fs::path p = dir / "e.hdf5";
  write_episode(p, testing::make_episode(20, 16, 16));
  const auto size = fs::file_size(p);
  for (double keep : {0.9, 0.5, 0.01}) {
    const fs::path cut = dir / ("cut" + std::to_string(int(keep * 100)) + ".hdf5");
    fs::copy_file(p, cut);
    fs::resize_file(cut, std::uintmax_t(double(size) * keep));
    expect_refused([&] { read_episode(cut); }, {cut.string()});
  }
  fs::remove_all(dir);
}

TEST(EpisodeIo, NotAnEpisodeIsRefused) {
  const fs::path dir = temp_dir("notepisode");
  std::ofstream(dir / "text.hdf5") << "hello";
  expect_refused([&] { read_episode(dir / "text.hdf5"); }, {"text.hdf5", "not an HDF5 file"});
  expect_refused([&] { read_episode(dir / "missing.hdf5"); }, {"missing.hdf5", "does not exist"});
  fs::remove_all(dir);
}

// Replaces dataset `name` in an existing file by one of the given shape.
void replace_dataset(const fs::path& p, const char* name, hid_t type, std::vector<hsize_t> dims) {
  hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  ASSERT_GE(H5Ldelete(f, name, H5P_DEFAULT), 0);
  hid_t sp = H5Screate_simple(int(dims.size()), dims.data(), nullptr);
  hid_t ds = H5Dcreate2(f, name, type, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(ds, 0);
  std::size_t n = 1;
  for (auto d : dims) n *= d;
  std::vector<double> ones(n, 1.0);
  H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, ones.data());
  H5Dclose(ds);
  H5Sclose(sp);
  H5Fclose(f);
}

TEST(EpisodeIo, WrongShapeOrTypeIsRefused) {
  const fs::path dir = temp_dir("shape");
  const fs::path p = dir / "e.hdf5";
  write_episode(p, testing::make_episode(10));
  fs::copy_file(p, dir / "a.hdf5");
  replace_dataset(dir / "a.hdf5", "/action", H5T_IEEE_F64LE, {10, 6});
  expect_refused([&] { read_episode(dir / "a.hdf5"); },
                 {"a.hdf5", "/action", "shape (10,6)", "(10,7)"});
  fs::copy_file(p, dir / "b.hdf5");
  replace_dataset(dir / "b.hdf5", "/observations/u", H5T_IEEE_F32LE, {9});
  expect_refused([&] { read_episode(dir / "b.hdf5"); }, {"b.hdf5", "/observations/u", "(9)"});
  fs::copy_file(p, dir / "c.hdf5");
  replace_dataset(dir / "c.hdf5", "/observations/qpos", H5T_STD_I32LE, {10, 6});
  expect_refused([&] { read_episode(dir / "c.hdf5"); }, {"c.hdf5", "/observations/qpos", "f64"});
  fs::copy_file(p, dir / "d.hdf5");
  hid_t f = H5Fopen((dir / "d.hdf5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  H5Ldelete(f, "/observations/contact_regime", H5P_DEFAULT);
  H5Fclose(f);
  expect_refused([&] { read_episode(dir / "d.hdf5"); },
                 {"d.hdf5", "missing dataset /observations/contact_regime"});
  fs::remove_all(dir);
}

TEST(EpisodeIo, InconsistentEpisodeIsNotWritten) {
  const fs::path dir = temp_dir("inconsistent");
  Episode e = testing::make_episode(8);
  e.u.pop_back();
  EXPECT_THROW(write_episode(dir / "e.hdf5", e), std::invalid_argument);
  e = testing::make_episode(8);
  e.images["wrist"].frames.resize(10);
  EXPECT_THROW(write_episode(dir / "e.hdf5", e), std::invalid_argument);
  EXPECT_FALSE(fs::exists(dir / "e.hdf5"));
  fs::remove_all(dir);
}

// A writer killed at a random moment leaves only files that load completely.
TEST(EpisodeIo, KilledWriterLeavesOnlyCompleteEpisodes) {
  const fs::path dir = temp_dir("killed");
  const Episode e = testing::make_episode(60, 96, 96, 10);
  for (int delay_ms : {5, 40, 120}) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      for (int i = 0;; ++i) write_episode(dir / ("episode_" + std::to_string(i) + ".hdf5"), e);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
  }
  int complete = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("episode_", 0) != 0) continue;  // the temporaries of killed writes start with '.'
    expect_same(e, read_episode(entry.path()));
    ++complete;
  }
  EXPECT_GT(complete, 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace clap::data
