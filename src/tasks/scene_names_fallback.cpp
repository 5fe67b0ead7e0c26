// Names of scene_spec.h for builds without clap_sim (which owns them). Only
// compiled when the clap_sim target does not exist.
#include <stdexcept>
#include <string>

#include "clap/sim/scene_spec.h"

namespace clap::sim {

const char* to_string(Task task) {
  switch (task) {
    case Task::kP1: return "P1";
    case Task::kP2: return "P2";
    case Task::kP4: return "P4";
  }
  return "?";
}
Task task_from_string(const std::string& name) {
  if (name == "P1") return Task::kP1;
  if (name == "P2") return Task::kP2;
  if (name == "P4") return Task::kP4;
  throw std::invalid_argument("unknown task '" + name + "' (expected P1, P2 or P4)");
}
const char* to_string(Colours c) { return c == Colours::kMono ? "mono" : "poly"; }
Colours colours_from_string(const std::string& name) {
  if (name == "mono") return Colours::kMono;
  if (name == "poly") return Colours::kPoly;
  throw std::invalid_argument("unknown colour setting '" + name + "' (expected mono or poly)");
}
int block_count(Task task) { return task == Task::kP1 ? 1 : task == Task::kP2 ? 2 : 4; }

}  // namespace clap::sim
