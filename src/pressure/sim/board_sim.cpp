// libsimavr harness for the pressure-board firmware (see board_sim.h).
#include "clap/pressure/board_sim.h"

#include <simavr/avr_adc.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_io.h>
#include <simavr/sim_irq.h>

#include <cstring>
#include <deque>
#include <stdexcept>

namespace clap::pressure {

struct BoardSim::Impl {
  avr_t* avr = nullptr;
  elf_firmware_t firmware{};
  std::vector<std::uint8_t> out;
  std::deque<std::uint8_t> pending_in;  // host -> board, fed while the receiver says XON
  bool rx_ready = true;
  avr_irq_t* uart_in = nullptr;
  avr_cycle_count_t total_cycles = 0;  // simulated cycles run, across resets

  static void on_uart_out(avr_irq_t*, uint32_t value, void* param) {
    static_cast<Impl*>(param)->out.push_back(static_cast<std::uint8_t>(value));
  }
  static void on_xon(avr_irq_t*, uint32_t, void* param) {
    auto* self = static_cast<Impl*>(param);
    self->rx_ready = true;
    self->pump_input();
  }
  static void on_xoff(avr_irq_t*, uint32_t, void* param) { static_cast<Impl*>(param)->rx_ready = false; }
  // Simulated time must not be paced against the wall clock.
  static void no_sleep(avr_t*, avr_cycle_count_t) {}

  void pump_input() {
    while (rx_ready && !pending_in.empty()) {
      const std::uint8_t b = pending_in.front();
      pending_in.pop_front();
      avr_raise_irq(uart_in, b);
    }
  }

  void configure_clock_and_supply() {
    avr->frequency = 16000000;
    avr->vcc = 5000;
    avr->avcc = 5000;
    avr->aref = 5000;
    avr->sleep = &Impl::no_sleep;
  }
};

BoardSim::BoardSim(const std::string& elf_path) : impl_(std::make_unique<Impl>()) {
  std::memset(&impl_->firmware, 0, sizeof(impl_->firmware));
  if (elf_read_firmware(elf_path.c_str(), &impl_->firmware) != 0) {
    throw std::runtime_error("BoardSim: cannot read firmware ELF '" + elf_path + "'");
  }
  impl_->avr = avr_make_mcu_by_name("atmega328p");
  if (impl_->avr == nullptr) throw std::runtime_error("BoardSim: simavr has no atmega328p core");
  avr_init(impl_->avr);
  avr_load_firmware(impl_->avr, &impl_->firmware);
  impl_->configure_clock_and_supply();

  std::uint32_t flags = 0;
  avr_ioctl(impl_->avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~AVR_UART_FLAG_STDIO;  // keep the binary stream off the console
  avr_ioctl(impl_->avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);

  avr_irq_register_notify(avr_io_getirq(impl_->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          &Impl::on_uart_out, impl_.get());
  avr_irq_register_notify(avr_io_getirq(impl_->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                          &Impl::on_xon, impl_.get());
  avr_irq_register_notify(avr_io_getirq(impl_->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                          &Impl::on_xoff, impl_.get());
  impl_->uart_in = avr_io_getirq(impl_->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
}

BoardSim::~BoardSim() {
  if (impl_ && impl_->avr) avr_terminate(impl_->avr);
}

void BoardSim::set_input_mv(std::uint32_t millivolts) {
  avr_raise_irq(avr_io_getirq(impl_->avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0), millivolts);
}

void BoardSim::send(const std::uint8_t* data, std::size_t n) {
  impl_->pending_in.insert(impl_->pending_in.end(), data, data + n);
  impl_->pump_input();
}

void BoardSim::run_for(double seconds) {
  avr_t* avr = impl_->avr;
  const avr_cycle_count_t start = avr->cycle;
  const auto target = start + static_cast<avr_cycle_count_t>(seconds * avr->frequency);
  while (avr->cycle < target) {
    const int state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      throw std::runtime_error("BoardSim: the simulated core stopped (state " + std::to_string(state) + ")");
    }
    impl_->pump_input();
  }
  impl_->total_cycles += avr->cycle - start;
}

std::vector<std::uint8_t> BoardSim::take_output() {
  std::vector<std::uint8_t> bytes;
  bytes.swap(impl_->out);
  return bytes;
}

double BoardSim::sim_time_s() const {
  return static_cast<double>(impl_->total_cycles) / impl_->avr->frequency;
}

void BoardSim::reset() {
  avr_reset(impl_->avr);  // simavr keeps the EEPROM array across reset
  impl_->configure_clock_and_supply();
}

}  // namespace clap::pressure
