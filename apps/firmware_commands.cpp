// `clap firmware ...`: flashing the pressure board (Arduino Uno R3) with avrdude.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "command_registry.h"

namespace {

#ifdef CLAP_FIRMWARE_HEX_PATH
constexpr const char* kDefaultHex = CLAP_FIRMWARE_HEX_PATH;
#else
constexpr const char* kDefaultHex = "";
#endif

struct FlashOptions {
  std::string port;
  std::string hex = kDefaultHex;
  std::string avrdude = "avrdude";
  bool dry_run = false;
};

// The Uno's bootloader (optiboot) speaks the STK500v1 ("arduino") protocol at 115200 baud.
std::vector<std::string> avrdude_args(const FlashOptions& o) {
  return {o.avrdude, "-p", "m328p", "-c", "arduino", "-b", "115200", "-P", o.port, "-U", "flash:w:" + o.hex + ":i"};
}

void flash(const FlashOptions& o) {
  if (o.hex.empty()) {
    throw clap::cli::CommandError("no firmware .hex: this build has no avr-gcc; pass --hex FILE");
  }
  const auto args = avrdude_args(o);
  std::string line;
  for (const auto& a : args) line += (line.empty() ? "" : " ") + a;
  std::printf("%s\n", line.c_str());
  std::fflush(stdout);
  if (o.dry_run) return;
  if (!std::filesystem::exists(o.hex)) throw clap::cli::CommandError("firmware file not found: " + o.hex);
  if (!std::filesystem::exists(o.port)) throw clap::cli::CommandError("serial port not found: " + o.port);
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw clap::cli::CommandError("cannot start avrdude (fork failed)");
  if (pid == 0) {
    execvp(argv[0], argv.data());
    std::fprintf(stderr, "clap: cannot run '%s' (is avrdude installed?)\n", argv[0]);
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw clap::cli::CommandError("avrdude failed (exit status " +
                                  std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
  }
}

}  // namespace

CLAP_REGISTER_COMMANDS(firmware, [](CLI::App& app) {
  auto* fw = app.add_subcommand("firmware", "Pressure-board firmware (Arduino Uno R3, ATmega328P)");
  fw->require_subcommand(1);
  auto opts = std::make_shared<FlashOptions>();
  auto* fl = fw->add_subcommand("flash", "Flash the board with avrdude (prints the command it runs)");
  fl->add_option("--port", opts->port, "serial device of the Uno, e.g. /dev/ttyACM0")->required();
  fl->add_option("--hex", opts->hex, "Intel HEX image")->capture_default_str();
  fl->add_option("--avrdude", opts->avrdude, "avrdude executable")->capture_default_str();
  fl->add_flag("--dry-run", opts->dry_run, "print the avrdude command only");
  fl->callback([opts] { flash(*opts); });
  auto* where = fw->add_subcommand("path", "Print where this build put the firmware image");
  where->callback([] {
    if (std::string(kDefaultHex).empty()) throw clap::cli::CommandError("this build has no avr-gcc: no firmware image");
    std::printf("%s\n", kDefaultHex);
  });
});
