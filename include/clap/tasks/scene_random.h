// Seeded scene randomisation (Sec. IV-A): pad and blocks in position and yaw
// (the full circle) over the reachable tabletop, never overlapping at the
// start, in both colour settings. Training scenes sit on a coarse jittered
// grid; evaluation scenes sit BETWEEN the training scenes (at offsets inside
// the grid's cells) and include near-edge cases and blocks touching each
// other or the pad. Every function is a pure function of its seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clap/common/rng.h"
#include "clap/sim/scene_spec.h"
#include "clap/tasks/task_layout.h"

namespace clap::tasks {

// The coarse grid the training scenes are drawn on. Nodes sit at
// origin + (i * cell, j * cell) in world x, y; yaw nodes at k * yaw_cell.
struct TrainingGrid {
  ReachableRegion region = pick_region();  // blocks; the pad's goals also stay in goal_region(task)
  double cell_m = 0.06;                  // spacing of training positions
  double yaw_cell_rad = 0.5235987755982988;  // 30 deg
  double jitter_fraction = 0.15;         // training: node +- this fraction of a cell
  double origin_x = 0.0, origin_y = 0.0;
  // Offset of (x, y) from its nearest node as a fraction of a cell, in [-0.5, 0.5].
  std::array<double, 2> cell_fraction(double x, double y) const;
  double yaw_cell_fraction(double yaw) const;
};

enum class SceneKind {
  kTraining,   // every object on a node, jittered
  kInterior,   // every object at an offset inside a cell (between training scenes)
  kNearEdge,   // evaluation: one object close to the region's boundary
  kTouching,   // evaluation: a block touching another block or the pad
};
const char* to_string(SceneKind kind);
SceneKind scene_kind_from_string(const std::string& name);  // throws std::invalid_argument

struct GeneratedScene {
  sim::SceneSpec spec;
  SceneKind kind = SceneKind::kTraining;
  // Objects placed by contact with another (kTouching) rather than on the
  // grid: block indices, or -1 for the pad. Empty otherwise.
  std::vector<int> placed_by_contact;
};

struct RandomiseOptions {
  TrainingGrid grid;
  double clearance_m = 0.01;   // minimum gap between objects in ordinary scenes
  int max_attempts = 20000;    // rejection sampling budget; exceeded -> std::runtime_error
};

// Block colours: mono = one colour for all; poly = distinct colours.
std::array<float, 3> block_colour(sim::Colours colours, int block_index);

// One training scene from `seed` (task, colours fixed by the caller).
GeneratedScene random_scene(sim::Task task, sim::Colours colours, std::uint64_t seed,
                            const RandomiseOptions& options = {});

// `count` evaluation scenes from `seed`: mostly kInterior, every 4th a
// kNearEdge and every 4th (offset by 2) a kTouching one.
std::vector<GeneratedScene> evaluation_scenes(sim::Task task, sim::Colours colours, int count,
                                              std::uint64_t seed,
                                              const RandomiseOptions& options = {});

// True if the footprints (oriented rectangles on the table) of any two
// objects, the pad included, overlap by more than `tolerance_m`.
bool objects_overlap(const sim::SceneSpec& scene, double tolerance_m = 0.0);
// Smallest gap between footprints of objects a and b (block index or -1 for
// the pad); negative when they overlap.
double footprint_gap(const sim::SceneSpec& scene, int a, int b);

// A free table pose for a block (disassembly targets): inside the region, the
// given clearance from every other object in `scene` and every position in
// `avoid` (footprint centres of further blocks), reachable. Throws
// std::runtime_error after options.max_attempts.
Pose random_free_block_pose(const sim::SceneSpec& scene, int moving_block, Rng& rng,
                            const RandomiseOptions& options = {});

}  // namespace clap::tasks
