// `clap pressure ...`: the pressure-sensing path from the command line
// (eq. 1 decoding, the board's live stream, recordings, characterisation,
// threshold updates, and the firmware under simavr as a stand-in board).
#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <thread>

#include "clap/pressure/characterise.h"
#include "clap/pressure/recording.h"
#include "clap/pressure/sensor_model.h"
#include "clap/pressure/source.h"
#ifdef CLAP_HAVE_BOARD_SIM
#include "clap/pressure/board_sim.h"
#endif
#include "command_registry.h"

namespace {

using clap::cli::CommandError;
using namespace clap::pressure;
using namespace std::chrono_literals;

std::atomic<bool> g_interrupted{false};
void on_sigint(int) { g_interrupted = true; }
void catch_sigint() { std::signal(SIGINT, on_sigint); }

clap_thresholds thresholds_from_volts(double tau_low_v, double tau_high_v) {
  const clap_thresholds t{clap::pressure::voltage_to_microvolts(tau_low_v),
                          clap::pressure::voltage_to_microvolts(tau_high_v)};
  if (!clap_thresholds_valid(&t)) {
    throw CommandError("thresholds need 0 < tau_low < tau_high (got " + std::to_string(tau_low_v) + " V, " +
                       std::to_string(tau_high_v) + " V)");
  }
  return t;
}

std::unique_ptr<SerialPressureSource> open_board(const std::string& port, int baud) {
  try {
    return std::make_unique<SerialPressureSource>(SerialOptions{port, baud});
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
}

std::vector<TimedSample> load(const std::string& path) {
  try {
    return read_recording(path);
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
}

// Records `seconds` of the stream (or until Ctrl-C).
std::vector<TimedSample> capture(SerialPressureSource& src, double seconds) {
  std::vector<TimedSample> all;
  const auto end = clap::pressure::SteadyClock::now() + std::chrono::duration<double>(seconds);
  while (clap::pressure::SteadyClock::now() < end && !g_interrupted) {
    std::this_thread::sleep_for(50ms);
    auto got = src.drain();
    all.insert(all.end(), got.begin(), got.end());
  }
  auto got = src.drain();
  all.insert(all.end(), got.begin(), got.end());
  return all;
}

void print_line(const ContactState& s, double rate_hz, const DecoderStats& st) {
  std::printf("\r%-8s %7.4f V  h=%d u=%.0f  age %6.1f ms  %6.1f Hz  crc %llu  lost %llu  health %-9s",
              std::string(clap::to_string(s.regime)).c_str(), s.voltage_v, s.held() ? 1 : 0, s.u(),
              s.age_s < 1e3 ? s.age_s * 1e3 : 0.0, rate_hz, static_cast<unsigned long long>(st.crc_errors),
              static_cast<unsigned long long>(st.samples_lost), std::string(to_string(s.health)).c_str());
  std::fflush(stdout);
}

struct MonitorOptions {
  std::string port, replay;
  int baud = CLAP_BOARD_BAUD;
  double seconds = 0;
};

void monitor(const MonitorOptions& o) {
  if (o.port.empty() == o.replay.empty()) throw CommandError("give exactly one of --port DEV or --replay FILE");
  if (!o.replay.empty()) {
    ReplayPressureSource src(load(o.replay));
    const auto& v = src.samples();
    if (v.empty()) throw CommandError("recording '" + o.replay + "' holds no samples");
    DecoderStats st;
    std::size_t i = 0;
    for (double t = v.front().host_time_s; t <= v.back().host_time_s + 1e-9; t += 0.1) {
      std::size_t n = 0;
      while (i < v.size() && v[i].host_time_s <= t) ++i, ++n;
      print_line(src.sample_at(t), n / 0.1, st);
      std::printf("\n");
    }
    return;
  }
  auto src = open_board(o.port, o.baud);
  catch_sigint();
  const auto start = clap::pressure::SteadyClock::now();
  while (!g_interrupted && (o.seconds <= 0 || clap::pressure::SteadyClock::now() - start <
                                                   std::chrono::duration<double>(o.seconds))) {
    std::this_thread::sleep_for(100ms);
    const auto got = src->drain();
    print_line(src->latest(), got.size() * 10.0, src->stats());
  }
  std::printf("\n");
}

void record(const std::string& port, int baud, const std::string& out, double seconds) {
  if (seconds <= 0) throw CommandError("--seconds must be > 0");
  write_recording(out, {});  // fails now (bad extension, unwritable) rather than after the capture
  auto src = open_board(port, baud);
  catch_sigint();
  const auto samples = capture(*src, seconds);
  write_recording(out, samples);
  const auto st = src->stats();
  // Rate on the board's clock: bytes queued in the port before the capture
  // started arrive at once and would inflate a host-clock rate.
  const double span_s =
      samples.size() > 1 ? (samples.back().sample.board_time_us - samples.front().sample.board_time_us) * 1e-6 : 0.0;
  std::printf("recorded %zu samples (%.1f Hz on the board clock) to %s; crc errors %llu, samples lost %llu\n",
              samples.size(), span_s > 0 ? (samples.size() - 1) / span_s : 0.0, out.c_str(),
              static_cast<unsigned long long>(st.crc_errors), static_cast<unsigned long long>(st.samples_lost));
}

std::string hex(const std::vector<std::uint8_t>& b) {
  std::string s;
  char buf[4];
  for (auto x : b) {
    std::snprintf(buf, sizeof buf, "%02X", x);
    s += (s.empty() ? "" : " ") + std::string(buf);
  }
  return s;
}

struct CharacteriseOptions {
  std::string port, replay, sealed_file, ambient_file;
  int baud = CLAP_BOARD_BAUD;
  double seconds = 3.0;
};

void characterise_cmd(const CharacteriseOptions& o) {
  Characterisation c;
  try {
    if (!o.sealed_file.empty() || !o.ambient_file.empty()) {
      if (o.sealed_file.empty() || o.ambient_file.empty()) {
        throw CommandError("--sealed-file and --ambient-file go together");
      }
      c = characterise(usable_voltages(load(o.sealed_file)), usable_voltages(load(o.ambient_file)));
    } else if (!o.replay.empty()) {
      c = characterise_sweep(usable_voltages(load(o.replay)));
    } else if (!o.port.empty()) {
      auto src = open_board(o.port, o.baud);
      std::printf("1/2 SEALED: pump on, press the cup flat onto a smooth face, then press Enter.");
      std::fflush(stdout);
      std::string line;
      std::getline(std::cin, line);
      std::printf("    measuring %.1f s ...\n", o.seconds);
      src->drain();
      const auto sealed = capture(*src, o.seconds);
      std::printf("2/2 AMBIENT: release (cup open to the air), then press Enter.");
      std::fflush(stdout);
      std::getline(std::cin, line);
      std::printf("    measuring %.1f s ...\n", o.seconds);
      src->drain();
      const auto ambient = capture(*src, o.seconds);
      c = characterise(usable_voltages(sealed), usable_voltages(ambient));
    } else {
      throw CommandError("give --port DEV, --replay FILE, or --sealed-file and --ambient-file");
    }
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  std::printf("sealed  endpoint: median %.4f V (1%%..99%% %.4f..%.4f V, %zu samples)\n", c.sealed.median_v,
              c.sealed.low_v, c.sealed.high_v, c.sealed.samples);
  std::printf("ambient endpoint: median %.4f V (1%%..99%% %.4f..%.4f V, %zu samples)\n", c.ambient.median_v,
              c.ambient.low_v, c.ambient.high_v, c.ambient.samples);
  const double tl = c.thresholds.tau_low_uv * 1e-6, th = c.thresholds.tau_high_uv * 1e-6;
  std::printf("proposed: tau_l = %.4f V, tau_h = %.4f V (paper's circuit: 0.0100, 0.2200)\n", tl, th);
  std::printf("store on the board:\n  clap pressure set-thresholds --port %s --tau-low %.6f --tau-high %.6f\n",
              o.port.empty() ? "DEV" : o.port.c_str(), tl, th);
  std::printf("command frame: %s\n", hex(encode_set_thresholds(c.thresholds)).c_str());
}

void set_thresholds(const std::string& port, int baud, double tau_low, double tau_high) {
  const auto t = thresholds_from_volts(tau_low, tau_high);
  auto src = open_board(port, baud);
  // Opening the port resets an Uno (DTR); its bootloader needs ~1.5 s, so resend until answered.
  const auto end = clap::pressure::SteadyClock::now() + 4s;
  while (clap::pressure::SteadyClock::now() < end) {
    src->set_thresholds(t);
    for (int i = 0; i < 10; ++i) {
      std::this_thread::sleep_for(50ms);
      const auto st = src->last_status();
      if (st && st->result != CLAP_STATUS_REPORT) {
        if (st->result == CLAP_STATUS_REJECTED) throw CommandError("the board rejected the thresholds");
        if (st->thresholds.tau_low_uv != t.tau_low_uv || st->thresholds.tau_high_uv != t.tau_high_uv) {
          throw CommandError("the board echoed different thresholds");
        }
        std::printf("stored in EEPROM: tau_l = %d uV, tau_h = %d uV (firmware v%d)\n", st->thresholds.tau_low_uv,
                    st->thresholds.tau_high_uv, st->version);
        return;
      }
    }
  }
  throw CommandError("no STATUS answer from the board on " + port + " within 4 s");
}

#ifdef CLAP_HAVE_BOARD_SIM
#ifdef CLAP_FIRMWARE_ELF_PATH
constexpr const char* kDefaultElf = CLAP_FIRMWARE_ELF_PATH;
#else
constexpr const char* kDefaultElf = "";
#endif

struct SimulateOptions {
  std::string elf = kDefaultElf;
  int mv = -1;  // fixed input; < 0 cycles sealed -> leaking -> open every 2 s
  double seconds = 0;
};

// The real firmware under simavr, its UART on a pty: try monitor/record without hardware.
void simulate_board(const SimulateOptions& o) {
  if (o.elf.empty()) throw CommandError("no firmware ELF (this build has no avr-gcc); pass --elf FILE");
  std::unique_ptr<BoardSim> sim;
  try {
    sim = std::make_unique<BoardSim>(o.elf);
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  int master = -1, slave = -1;
  char name[256];
  if (openpty(&master, &slave, name, nullptr, nullptr) != 0) throw CommandError("openpty failed");
  termios tio{};
  tcgetattr(slave, &tio);
  cfmakeraw(&tio);
  tcsetattr(slave, TCSANOW, &tio);
  fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
  std::printf("simulated pressure board on %s (Ctrl-C to stop)\n  try: clap pressure monitor --port %s\n", name,
              name);
  std::fflush(stdout);
  catch_sigint();
  constexpr double kStepS = 0.005;
  auto next = clap::pressure::SteadyClock::now();
  const auto start = next;
  while (!g_interrupted) {
    const double t = std::chrono::duration<double>(clap::pressure::SteadyClock::now() - start).count();
    if (o.seconds > 0 && t >= o.seconds) break;
    const std::uint32_t cycle_mv[3] = {4, 100, 236};  // the default circuit's sealed, leaking, ambient
    sim->set_input_mv(o.mv >= 0 ? static_cast<std::uint32_t>(o.mv) : cycle_mv[static_cast<int>(t / 2.0) % 3]);
    std::uint8_t in[64];
    const ssize_t n = ::read(master, in, sizeof in);
    if (n > 0) sim->send(in, static_cast<std::size_t>(n));
    sim->run_for(kStepS);
    const auto out = sim->take_output();
    if (!out.empty() && ::write(master, out.data(), out.size()) < 0) {
      // No reader on the slave side yet: the bytes are dropped, as on a real line.
    }
    next += std::chrono::duration_cast<clap::pressure::SteadyClock::duration>(std::chrono::duration<double>(kStepS));
    std::this_thread::sleep_until(next);  // absolute deadlines: simulated time tracks wall time
  }
  ::close(master);
  ::close(slave);
}
#endif

void add_pressure_commands(CLI::App& app) {
  auto* p = app.add_subcommand("pressure", "Pressure sensing: eq. (1) regimes from the line-pressure board");
  p->require_subcommand(1);

  {
    auto* c = p->add_subcommand("classify", "Print the eq. (1) regime of a board voltage");
    auto v = std::make_shared<double>(0.0);
    auto lo = std::make_shared<double>(CLAP_TAU_LOW_UV_DEFAULT * 1e-6);
    auto hi = std::make_shared<double>(CLAP_TAU_HIGH_UV_DEFAULT * 1e-6);
    c->add_option("--voltage", *v, "board signal v_t, volts")->required();
    c->add_option("--tau-low", *lo, "tau_l, volts")->capture_default_str();
    c->add_option("--tau-high", *hi, "tau_h, volts")->capture_default_str();
    c->callback([v, lo, hi] {
      if (*v < 0) throw CommandError("--voltage must be >= 0 V");
      const auto t = thresholds_from_volts(*lo, *hi);
      const auto r = static_cast<clap::ContactRegime>(clap_classify_uv(voltage_to_microvolts(*v), &t));
      std::printf("%s (h_t = %d, u_t = %.0f)\n", std::string(clap::to_string(r)).c_str(), clap::is_held(r) ? 1 : 0,
                  clap::u_from_regime(r));
    });
  }
  {
    auto o = std::make_shared<MonitorOptions>();
    auto* c = p->add_subcommand("monitor", "Live regime, voltage, rate and errors (one refreshing line)");
    c->add_option("--port", o->port, "serial device of the board");
    c->add_option("--replay", o->replay, "replay a recording (.csv/.h5) instead");
    c->add_option("--baud", o->baud, "baud rate")->capture_default_str();
    c->add_option("--seconds", o->seconds, "stop after this long (0: until Ctrl-C)");
    c->callback([o] { monitor(*o); });
  }
  {
    auto port = std::make_shared<std::string>(), out = std::make_shared<std::string>();
    auto baud = std::make_shared<int>(CLAP_BOARD_BAUD);
    auto seconds = std::make_shared<double>(10.0);
    auto* c = p->add_subcommand("record", "Record the stream with host timestamps (.csv or .h5 by extension)");
    c->add_option("--port", *port, "serial device of the board")->required();
    c->add_option("--out", *out, "output file, .csv or .h5")->required();
    c->add_option("--baud", *baud, "baud rate")->capture_default_str();
    c->add_option("--seconds", *seconds, "duration")->capture_default_str();
    c->callback([=] {
      try {
        record(*port, *baud, *out, *seconds);
      } catch (const std::runtime_error& e) {
        if (dynamic_cast<const CommandError*>(&e)) throw;
        throw CommandError(e.what());
      }
    });
  }
  {
    auto o = std::make_shared<CharacteriseOptions>();
    auto* c = p->add_subcommand("characterise",
                                "Measure the sealed and ambient endpoints and propose tau_l, tau_h just inside them");
    c->add_option("--port", o->port, "serial device of the board (interactive: prompts on stdin)");
    c->add_option("--replay", o->replay, "one recording holding both endpoints");
    c->add_option("--sealed-file", o->sealed_file, "recording of the sealed endpoint");
    c->add_option("--ambient-file", o->ambient_file, "recording of the ambient endpoint");
    c->add_option("--baud", o->baud, "baud rate")->capture_default_str();
    c->add_option("--seconds", o->seconds, "measuring time per endpoint")->capture_default_str();
    c->callback([o] { characterise_cmd(*o); });
  }
  {
    auto port = std::make_shared<std::string>();
    auto baud = std::make_shared<int>(CLAP_BOARD_BAUD);
    auto lo = std::make_shared<double>(0), hi = std::make_shared<double>(0);
    auto* c = p->add_subcommand("set-thresholds", "Store tau_l, tau_h in the board's EEPROM (no reflashing)");
    c->add_option("--port", *port, "serial device of the board")->required();
    c->add_option("--baud", *baud, "baud rate")->capture_default_str();
    c->add_option("--tau-low", *lo, "tau_l, volts")->required();
    c->add_option("--tau-high", *hi, "tau_h, volts")->required();
    c->callback([=] { set_thresholds(*port, *baud, *lo, *hi); });
  }
#ifdef CLAP_HAVE_BOARD_SIM
  {
    auto o = std::make_shared<SimulateOptions>();
    auto pty = std::make_shared<bool>(true);  // --pty is the only transport
    auto* c = p->add_subcommand("simulate-board", "Run the firmware under simavr with its UART on a pty");
    c->add_flag("--pty", *pty, "expose the UART as a pseudo-terminal (default)");
    c->add_option("--elf", o->elf, "firmware ELF")->capture_default_str();
    c->add_option("--mv", o->mv, "fixed A0 input in mV (default: cycle sealed/leaking/open every 2 s)");
    c->add_option("--seconds", o->seconds, "stop after this long (0: until Ctrl-C)");
    c->callback([o, pty] { simulate_board(*o); });
  }
#endif
}

}  // namespace

// A named function, not a lambda: the macro cannot take the commas of a long body.
CLAP_REGISTER_COMMANDS(pressure, add_pressure_commands);
