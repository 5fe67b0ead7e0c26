// What a simulated scene contains, independent of MuJoCo: the task, the pad,
// the blocks with their poses and colours. A SceneSpec is plain data: it is
// what randomisation produces, what evaluation serialises to JSON, and what
// the MJCF builder turns into a model.
//
// World frame: the arm's base frame. Origin at the Z1's base, x forward, z up;
// the table top is the plane z = 0 (the arm stands on the table).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace clap::sim {

enum class Task { kP1, kP2, kP4 };  // Sec. IV-A: one block on a pad; a stack of two; two stacks of two

inline constexpr double kBlockEdgeM = 0.080;       // 80 mm cubes
inline constexpr double kPadThicknessM = 0.002;    // a flat mat
inline constexpr double kPadSmallM[2] = {0.100, 0.100};  // P1, P2
inline constexpr double kPadLongM[2] = {0.180, 0.100};   // P4 (two-fold symmetric)

enum class Colours { kMono, kPoly };

struct BlockSpec {
  std::string name;                // "block0", "block1", ... in stacking order
  std::array<double, 3> position{};  // centre, metres, world frame
  double yaw = 0.0;                // rad about world z
  std::array<float, 3> rgb{0.8f, 0.2f, 0.2f};
};

struct PadSpec {
  std::array<double, 2> position{};  // centre on the table, metres
  double yaw = 0.0;
  std::array<double, 2> size{kPadSmallM[0], kPadSmallM[1]};  // x, y extents in the pad frame
  std::array<float, 3> rgb{0.15f, 0.15f, 0.15f};
};

struct SceneSpec {
  Task task = Task::kP1;
  Colours colours = Colours::kMono;
  std::uint64_t seed = 0;
  PadSpec pad;
  std::vector<BlockSpec> blocks;   // 1 (P1), 2 (P2), 4 (P4)
  std::string instruction;         // identical for both colour settings, never names a colour
};

const char* to_string(Task task);
Task task_from_string(const std::string& name);  // throws std::invalid_argument on a bad name
const char* to_string(Colours colours);
Colours colours_from_string(const std::string& name);
int block_count(Task task);

}  // namespace clap::sim
