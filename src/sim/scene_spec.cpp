// Names of the scene's enums (they appear in JSON and on the command line).
#include "clap/sim/scene_spec.h"

#include <stdexcept>

namespace clap::sim {

const char* to_string(Task task) {
  switch (task) {
    case Task::kP1: return "P1";
    case Task::kP2: return "P2";
    case Task::kP4: return "P4";
  }
  return "P1";
}

Task task_from_string(const std::string& name) {
  if (name == "P1" || name == "p1") return Task::kP1;
  if (name == "P2" || name == "p2") return Task::kP2;
  if (name == "P4" || name == "p4") return Task::kP4;
  throw std::invalid_argument("unknown task '" + name + "' (expected P1, P2 or P4)");
}

const char* to_string(Colours colours) {
  return colours == Colours::kMono ? "mono" : "poly";
}

Colours colours_from_string(const std::string& name) {
  if (name == "mono") return Colours::kMono;
  if (name == "poly") return Colours::kPoly;
  throw std::invalid_argument("unknown colour setting '" + name + "' (expected mono or poly)");
}

int block_count(Task task) {
  switch (task) {
    case Task::kP1: return 1;
    case Task::kP2: return 2;
    case Task::kP4: return 4;
  }
  return 1;
}

}  // namespace clap::sim
