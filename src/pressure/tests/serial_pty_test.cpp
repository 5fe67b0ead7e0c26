// SerialReader and SerialPressureSource over a real pseudo-terminal pair:
// a writer thread plays the board on the master side.
#include <gtest/gtest.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <random>
#include <thread>

#include "clap/pressure/serial_reader.h"
#include "clap/pressure/source.h"

namespace clap::pressure {
namespace {

using namespace std::chrono_literals;

struct Pty {
  int master = -1, slave = -1;
  std::string name;
  Pty() {
    char buf[256];
    if (openpty(&master, &slave, buf, nullptr, nullptr) != 0) throw std::runtime_error("openpty failed");
    name = buf;
    termios t{};
    tcgetattr(slave, &t);
    cfmakeraw(&t);
    tcsetattr(slave, TCSANOW, &t);
  }
  ~Pty() {
    close_master();
    if (slave >= 0) ::close(slave);
  }
  void close_master() {
    if (master >= 0) ::close(master);
    master = -1;
  }
  void write(const std::vector<std::uint8_t>& b) const {
    std::size_t done = 0;
    while (done < b.size()) {
      const ssize_t n = ::write(master, b.data() + done, b.size() - done);
      if (n <= 0) throw std::runtime_error("pty write failed");
      done += static_cast<std::size_t>(n);
    }
  }
};

std::vector<std::uint8_t> frame(std::uint16_t seq, clap_regime r = CLAP_REGIME_SEALED, std::uint16_t adc = 4) {
  return encode_sample({seq, static_cast<std::uint32_t>(seq * 3333u), adc, static_cast<std::uint8_t>(r), 0});
}

// Waits until pred() or the timeout; returns pred().
template <class Pred>
bool wait_for(Pred pred, std::chrono::milliseconds timeout) {
  const auto end = SteadyClock::now() + timeout;
  while (!pred() && SteadyClock::now() < end) std::this_thread::sleep_for(1ms);
  return pred();
}

TEST(SerialReader, RejectsAMissingDeviceAndABadBaud) {
  EXPECT_THROW(SerialReader({"/dev/does-not-exist-clap", 115200}, {}), std::runtime_error);
  Pty pty;
  EXPECT_THROW(SerialReader({pty.name, 12345}, {}), std::invalid_argument);
}

TEST(SerialReader, RecoversFromGarbageTruncationAndBursts) {
  Pty pty;
  std::mutex mu;
  std::vector<TimedSample> got;
  SerialReader reader({pty.name, 115200}, [&](const TimedSample& s) {
    std::lock_guard<std::mutex> lock(mu);
    got.push_back(s);
  });
  std::uint16_t seq = 0;
  for (int i = 0; i < 20; ++i) pty.write(frame(seq++));
  std::mt19937 rng(11);
  std::vector<std::uint8_t> garbage(300);
  for (auto& b : garbage) b = static_cast<std::uint8_t>(rng());
  pty.write(garbage);
  auto cut = frame(seq++);
  cut.resize(7);
  pty.write(cut);  // truncated frame: its seq is lost
  for (int i = 0; i < 20; ++i) pty.write(frame(seq++));
  std::vector<std::uint8_t> burst;
  for (int i = 0; i < 200; ++i) {
    auto f = frame(seq++);
    burst.insert(burst.end(), f.begin(), f.end());
  }
  pty.write(burst);  // 3200 bytes at once
  ASSERT_TRUE(wait_for([&] {
    std::lock_guard<std::mutex> lock(mu);
    return !got.empty() && got.back().sample.seq == seq - 1;
  }, 2000ms));
  std::lock_guard<std::mutex> lock(mu);
  // Random bytes may hide a sync; what matters: every good frame after them arrived.
  std::size_t after = 0;
  for (const auto& s : got) after += s.sample.seq > 20 ? 1 : 0;
  EXPECT_EQ(after, 220u);
  EXPECT_GE(reader.stats().skipped_bytes, 250u);
  EXPECT_GE(reader.stats().samples_lost, 1u);  // the truncated one
  for (std::size_t i = 1; i < got.size(); ++i) EXPECT_GE(got[i].host_time_s, got[i - 1].host_time_s);
}

TEST(SerialPressureSource, ReportsUnknownWithin25msOfTheWriterStopping) {
  Pty pty;
  SerialPressureSource source({pty.name, 115200});
  std::atomic<bool> stop{false};
  std::atomic<double> last_write{0.0};
  std::atomic<bool> done{false};
  std::thread writer([&] {
    auto next = SteadyClock::now();
    for (std::uint16_t seq = 0; !stop; ++seq) {
      pty.write(frame(seq));
      last_write = steady_now_s();
      next += std::chrono::microseconds(3333);
      std::this_thread::sleep_until(next);
      if (seq == 150) break;  // 0.5 s of stream, then silence
    }
    done = true;
  });
  // While streaming, a sealed board reads held.
  ASSERT_TRUE(wait_for([&] { return source.latest().held(); }, 1000ms));
  // Poll as the 30 Hz loop would, only faster. The safety property: no poll
  // later than 25 ms after the last frame may read held (an oversleeping
  // poller only polls less often, it cannot break this).
  double last_held_poll = 0;
  while (!done || steady_now_s() - last_write.load() < 0.1) {
    if (source.latest().held()) last_held_poll = steady_now_s();
    std::this_thread::sleep_for(1ms);
  }
  writer.join();
  const double stopped = last_write.load();
  EXPECT_LT(last_held_poll - stopped, 0.025) << "held " << (last_held_poll - stopped) * 1e3 << " ms after the stream";
  EXPECT_GT(last_held_poll, stopped - 0.02) << "the polls did not see the stream while it ran";
  const auto state = source.latest();
  EXPECT_EQ(state.regime, ContactRegime::kUnknown);
  EXPECT_EQ(state.health, Health::kStale);
  // Deterministic: at 25 ms after the last frame the synchronised state is unknown.
  EXPECT_FALSE(source.sample_at(stopped + 0.025).held());
  EXPECT_EQ(source.stats().seq_gaps, 0u);
  EXPECT_GE(source.drain().size(), 140u);
  // Disconnect: the reader notices the hang-up, the state stays unknown.
  pty.close_master();
  ::close(pty.slave);
  pty.slave = -1;
  EXPECT_TRUE(wait_for([&] { return !source.connected(); }, 500ms)) << "hang-up not noticed";
  EXPECT_EQ(source.latest().regime, ContactRegime::kUnknown);
}

TEST(SerialPressureSource, ACrcBurstReadsUnknownThenRecovers) {
  Pty pty;
  SerialPressureSource source({pty.name, 115200});
  std::uint16_t seq = 0;
  auto stream_for = [&](std::chrono::milliseconds d, bool corrupt) {
    auto next = SteadyClock::now();
    const auto end = next + d;
    while (SteadyClock::now() < end) {
      auto f = frame(seq++);
      if (corrupt) f[9] ^= 0x10;
      pty.write(f);
      next += std::chrono::microseconds(3333);
      std::this_thread::sleep_until(next);
    }
  };
  stream_for(100ms, false);
  EXPECT_TRUE(source.latest().held());
  // Corrupt frames interleaved with good ones: each good frame is fresh, yet
  // the burst makes the state untrustworthy.
  for (int i = 0; i < 6; ++i) {
    stream_for(4ms, true);
    stream_for(4ms, false);
  }
  const auto during = source.latest();
  EXPECT_EQ(during.health, Health::kCrcBurst);
  EXPECT_FALSE(during.held());
  stream_for(150ms, false);
  EXPECT_TRUE(source.latest().held());
  EXPECT_GE(source.stats().crc_errors, 6u);
}

}  // namespace
}  // namespace clap::pressure
