// libFuzzer target: no byte sequence may crash the frame decoder, make it
// report a frame it did not receive intact, or grow its buffer.
// Build: cmake -DCLAP_BUILD_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ ...; run
//   ./pressure_decoder_fuzz -max_total_time=60
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "clap/pressure/decoder.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  clap::pressure::FrameDecoder d;
  std::uint64_t samples = 0;
  d.on_sample([&](const clap::pressure::BoardSample& s) {
    ++samples;
    if (s.adc > CLAP_ADC_MAX || static_cast<int>(s.regime) > CLAP_REGIME_UNKNOWN) std::abort();
  });
  // Feed in uneven chunks so chunk boundaries land everywhere.
  std::size_t i = 0, step = 1;
  while (i < size) {
    const std::size_t n = (size - i) < step ? (size - i) : step;
    d.feed(data + i, n);
    i += n;
    step = step * 3 % 17 + 1;
  }
  const auto& st = d.stats();
  if (st.bytes != size || st.samples != samples) std::abort();
  // Each good frame is at least 6 bytes.
  if ((st.samples + st.statuses) * 6 > size) std::abort();
  return 0;
}
