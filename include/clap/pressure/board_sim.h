// The pressure-board firmware running under simavr (libsimavr), for tests
// and `clap pressure simulate-board`: the real .elf built by avr-gcc, on a
// simulated ATmega328P at 16 MHz with VCC = AVCC = AREF = 5000 mV (unset,
// simavr's reference silently reads 3300 mV). Time is simulated: run_for()
// advances the CPU as fast as the host allows (the sleep callback is
// replaced, otherwise simavr paces sleeps at 1x real time).
//
// The analogue input is whole millivolts on ADC0 (A0); simavr converts
// count = mV * 1023 / Vref, truncated, so a test input should not sit on a
// threshold. EEPROM contents survive reset(), as on the part.
//
// Not thread-safe: one thread drives one BoardSim.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace clap::pressure {

class BoardSim final {
 public:
  // Loads the ELF; throws std::runtime_error naming the file if it cannot.
  explicit BoardSim(const std::string& elf_path);
  ~BoardSim();
  BoardSim(const BoardSim&) = delete;
  BoardSim& operator=(const BoardSim&) = delete;

  // The voltage on A0, millivolts (>= 0); holds until changed.
  void set_input_mv(std::uint32_t millivolts);
  // Bytes into the UART receiver (host -> board); delivered at the UART's pace.
  void send(const std::uint8_t* data, std::size_t n);
  void send(const std::vector<std::uint8_t>& bytes) { send(bytes.data(), bytes.size()); }
  // Runs the CPU for `seconds` of simulated time; throws if the core crashes.
  void run_for(double seconds);
  // Bytes the board transmitted since the last call.
  std::vector<std::uint8_t> take_output();
  // Simulated time since construction (not reset by reset()), seconds.
  double sim_time_s() const;
  // Hardware reset (as the Uno's DTR pulse does); EEPROM is kept.
  void reset();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace clap::pressure
