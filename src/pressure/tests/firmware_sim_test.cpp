// Acceptance test of the pressure-board firmware: the real .elf from avr-gcc,
// run under simavr (BoardSim), its UART decoded by the host FrameDecoder.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "clap/pressure/board_sim.h"
#include "clap/pressure/decoder.h"

namespace clap::pressure {
namespace {

// The bare avr-gcc image, and the Arduino-IDE sketch built against the
// Arduino core where that core is installed: both must behave the same.
#ifdef CLAP_FIRMWARE_ELF_PATH
constexpr const char* kElf = CLAP_FIRMWARE_ELF_PATH;
#else
constexpr const char* kElf = "";
#endif
#ifdef CLAP_SKETCH_ELF_PATH
constexpr const char* kSketchElf = CLAP_SKETCH_ELF_PATH;
#else
constexpr const char* kSketchElf = "";
#endif

constexpr std::uint32_t kVrefMv = 1100;  // internal reference the firmware selects

// What simavr's ADC produces for an input (mV * 1023 / Vref, truncated).
std::uint16_t sim_count(std::uint32_t mv) {
  const std::uint32_t c = mv * 1023u / kVrefMv;
  return static_cast<std::uint16_t>(c > 1023 ? 1023 : c);
}

class Board : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    const std::string elf = GetParam() == "bare" ? kElf : kSketchElf;
    if (std::string(kElf).empty()) GTEST_SKIP() << "avr-gcc not found at configure time: firmware not built";
    if (elf.empty()) GTEST_SKIP() << "Arduino AVR core (arduino-core-avr) not installed: sketch image not built";
    ASSERT_TRUE(std::filesystem::exists(elf)) << "firmware ELF missing: " << elf;
    sim = std::make_unique<BoardSim>(elf);
    decoder.on_sample([this](const BoardSample& s) { samples.push_back(s); });
    decoder.on_status([this](const clap_status_frame& s) { statuses.push_back(s); });
  }
  void run(double seconds) {
    sim->run_for(seconds);
    decoder.feed(sim->take_output());
  }
  // Regime of the samples taken after the input settled (the first 10 ms are dropped).
  ContactRegime settled_regime(std::uint32_t mv) {
    sim->set_input_mv(mv);
    run(0.01);
    samples.clear();
    run(0.05);
    EXPECT_GE(samples.size(), 10u);
    for (const auto& s : samples) {
      EXPECT_EQ(s.adc, sim_count(mv)) << mv << " mV";
      EXPECT_EQ(s.regime, samples.front().regime) << "regime flickers at a steady " << mv << " mV";
    }
    return samples.empty() ? ContactRegime::kUnknown : samples.back().regime;
  }

  std::unique_ptr<BoardSim> sim;
  FrameDecoder decoder;
  std::vector<BoardSample> samples;
  std::vector<clap_status_frame> statuses;
};

TEST_P(Board, BootsWithDefaultThresholdsInAStatusFrame) {
  run(0.05);
  ASSERT_FALSE(statuses.empty());
  EXPECT_EQ(statuses.front().result, CLAP_STATUS_REPORT);
  EXPECT_EQ(statuses.front().source, CLAP_THRESHOLDS_DEFAULT);
  EXPECT_EQ(statuses.front().thresholds.tau_low_uv, CLAP_TAU_LOW_UV_DEFAULT);
  EXPECT_EQ(statuses.front().thresholds.tau_high_uv, CLAP_TAU_HIGH_UV_DEFAULT);
  EXPECT_EQ(statuses.front().version, CLAP_FIRMWARE_VERSION);
}

TEST_P(Board, RegimesSwitchJustBelowAndAboveEachThreshold) {
  // eq. (1) with tau_l = 10 mV, tau_h = 220 mV; inputs 1 mV either side.
  EXPECT_EQ(settled_regime(9), ContactRegime::kSealed);
  EXPECT_EQ(settled_regime(11), ContactRegime::kLeaking);
  EXPECT_EQ(settled_regime(219), ContactRegime::kLeaking);
  EXPECT_EQ(settled_regime(221), ContactRegime::kOpen);
  EXPECT_EQ(settled_regime(4), ContactRegime::kSealed);  // the default sealed endpoint
  // The board and the host run the same eq. (1) on the same microvolts.
  const clap_thresholds t = clap_default_thresholds();
  for (std::uint32_t mv : {9u, 11u, 219u, 221u}) {
    EXPECT_EQ(static_cast<int>(settled_regime(mv)), clap_classify_uv(clap_adc_to_uv(sim_count(mv)), &t));
  }
  EXPECT_EQ(decoder.stats().crc_errors, 0u);
}

TEST_P(Board, SustainedRailsReadUnknownAndRaiseTheFault) {
  for (std::uint32_t mv : {0u, 1500u}) {
    sim->set_input_mv(mv);
    run(0.01);
    samples.clear();
    run(0.1);  // 30 samples on the rail
    ASSERT_GE(samples.size(), 20u);
    for (const auto& s : samples) {
      EXPECT_EQ(s.regime, ContactRegime::kUnknown) << mv << " mV must never classify";
      EXPECT_TRUE(s.flags & CLAP_FLAG_AT_RAIL);
    }
    EXPECT_TRUE(samples.back().flags & CLAP_FLAG_RAIL_FAULT);
    sim->set_input_mv(100);  // off the rail: the fault clears on the next sample
    run(0.01);
    samples.clear();
    run(0.02);
    ASSERT_FALSE(samples.empty());
    EXPECT_EQ(samples.back().flags & (CLAP_FLAG_AT_RAIL | CLAP_FLAG_RAIL_FAULT), 0);
    EXPECT_EQ(samples.back().regime, ContactRegime::kLeaking);
  }
}

TEST_P(Board, Streams300HzWithoutSequenceGaps) {
  sim->set_input_mv(120);
  run(0.02);
  samples.clear();
  const double t0 = sim->sim_time_s();
  run(2.0);
  const double elapsed = sim->sim_time_s() - t0;
  ASSERT_GT(samples.size(), 500u);
  // Board timestamps: mean period over the run.
  const double board_span_s = (samples.back().board_time_us - samples.front().board_time_us) * 1e-6;
  const double board_rate = (samples.size() - 1) / board_span_s;
  EXPECT_NEAR(board_rate, 300.0, 3.0);
  // Frames per simulated second (independent of the board's own clock).
  EXPECT_NEAR(samples.size() / elapsed, 300.0, 3.0);
  // Board time against simulated time: the board clock is the crystal.
  EXPECT_NEAR(board_span_s, elapsed, 0.01 * elapsed);
  RecordProperty("board_rate_hz", std::to_string(board_rate));
  RecordProperty("frames_per_sim_s", std::to_string(samples.size() / elapsed));
  std::printf("board clock %.3f Hz, %.3f frames per simulated second\n", board_rate, samples.size() / elapsed);
  for (std::size_t i = 1; i < samples.size(); ++i) {
    ASSERT_EQ(static_cast<std::uint16_t>(samples[i - 1].seq + 1), samples[i].seq) << "gap at " << i;
    EXPECT_EQ(samples[i].flags & CLAP_FLAG_OVERRUN, 0);
  }
  EXPECT_EQ(decoder.stats().seq_gaps, 0u);
  EXPECT_EQ(decoder.stats().crc_errors, 0u);
}

TEST_P(Board, ThresholdCommandTakesEffectAndSurvivesReset) {
  sim->set_input_mv(30);  // leaking under the defaults
  run(0.05);
  EXPECT_EQ(settled_regime(30), ContactRegime::kLeaking);

  statuses.clear();
  sim->send(encode_set_thresholds({50000, 150000}));
  run(0.05);
  ASSERT_EQ(statuses.size(), 1u);
  EXPECT_EQ(statuses[0].result, CLAP_STATUS_ACCEPTED);
  EXPECT_EQ(statuses[0].source, CLAP_THRESHOLDS_EEPROM);
  EXPECT_EQ(statuses[0].thresholds.tau_low_uv, 50000);
  EXPECT_EQ(statuses[0].thresholds.tau_high_uv, 150000);
  EXPECT_EQ(settled_regime(30), ContactRegime::kSealed);   // 30 mV < new tau_l
  EXPECT_EQ(settled_regime(160), ContactRegime::kOpen);    // 160 mV >= new tau_h

  // tau_l >= tau_h is rejected and changes nothing (raw frame: the host encoder refuses it).
  statuses.clear();
  std::vector<std::uint8_t> bad(CLAP_FRAME_MAX_BYTES);
  const clap_thresholds inverted{150000, 50000};
  bad.resize(clap_pack_set_thresholds(&inverted, bad.data()));
  sim->send(bad);
  run(0.05);
  ASSERT_EQ(statuses.size(), 1u);
  EXPECT_EQ(statuses[0].result, CLAP_STATUS_REJECTED);
  EXPECT_EQ(statuses[0].thresholds.tau_low_uv, 50000);

  // Reset: the thresholds come back from EEPROM.
  statuses.clear();
  sim->reset();
  sim->set_input_mv(30);
  run(0.05);
  ASSERT_FALSE(statuses.empty());
  EXPECT_EQ(statuses[0].result, CLAP_STATUS_REPORT);
  EXPECT_EQ(statuses[0].source, CLAP_THRESHOLDS_EEPROM);
  EXPECT_EQ(statuses[0].thresholds.tau_low_uv, 50000);
  EXPECT_EQ(statuses[0].thresholds.tau_high_uv, 150000);
  EXPECT_EQ(settled_regime(30), ContactRegime::kSealed);
  EXPECT_GE(decoder.stats().restarts, 1u);
}

TEST_P(Board, CorruptCommandFramesAreIgnored) {
  statuses.clear();
  auto frame = encode_set_thresholds({50000, 150000});
  frame[6] ^= 0x01;  // payload bit flip: CRC fails
  std::vector<std::uint8_t> noise = {0x00, 0xA5, 0x13, 0xA5, 0x5A, 0xFF};
  sim->send(noise);
  sim->send(frame);
  run(0.05);
  EXPECT_TRUE(statuses.empty() || statuses.back().result == CLAP_STATUS_REPORT);
  EXPECT_EQ(settled_regime(30), ContactRegime::kLeaking);  // defaults still in force
  sim->send(encode_get_status());
  statuses.clear();
  run(0.05);
  ASSERT_EQ(statuses.size(), 1u);
  EXPECT_EQ(statuses[0].thresholds.tau_low_uv, CLAP_TAU_LOW_UV_DEFAULT);
}

INSTANTIATE_TEST_SUITE_P(Images, Board, ::testing::Values("bare", "arduino_sketch"),
                         [](const ::testing::TestParamInfo<std::string>& i) { return i.param; });

}  // namespace
}  // namespace clap::pressure
