// Each subsystem contributes its `clap` subcommands from its own
// apps/<subsystem>_commands.cpp through one static registration, so the main
// program never switches on subsystems and no file is shared between them.
//
//   CLAP_REGISTER_COMMANDS(pressure, [](CLI::App& app) { ... });
//
// Commands return through CommandError for user-facing failures: main prints
// the message (no stack trace) and exits with status 1.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace clap::cli {

struct CommandError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Registration {
  const char* name;
  std::function<void(CLI::App&)> add;
};

std::vector<Registration>& registry();

struct Registrar {
  Registrar(const char* name, std::function<void(CLI::App&)> add) {
    registry().push_back({name, std::move(add)});
  }
};

}  // namespace clap::cli

// Variadic so that commas inside the lambda (braced initialisers) need no
// extra parentheses.
#define CLAP_REGISTER_COMMANDS(name, ...) \
  static const ::clap::cli::Registrar clap_commands_registrar_##name(#name, __VA_ARGS__)
