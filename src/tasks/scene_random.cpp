#include "clap/tasks/scene_random.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "geometry.h"

namespace clap::tasks {
namespace {

// An oriented rectangle on the table.
struct Footprint {
  double cx, cy, yaw, hx, hy;
};

Footprint block_footprint(const sim::BlockSpec& b) {
  return {b.position[0], b.position[1], b.yaw, kHalfEdgeM, kHalfEdgeM};
}
Footprint pad_footprint(const sim::PadSpec& p) {
  return {p.position[0], p.position[1], p.yaw, p.size[0] / 2, p.size[1] / 2};
}
Footprint footprint_of(const sim::SceneSpec& s, int index) {
  return index < 0 ? pad_footprint(s.pad) : block_footprint(s.blocks.at(index));
}

// Signed separation of two oriented rectangles by the separating-axis test:
// the largest gap along any of the four edge normals (negative = overlap
// depth). Where the closest features are two corners this underestimates
// the true gap, which only makes clearance checks stricter.
double separation(const Footprint& a, const Footprint& b) {
  double best = -1e9;
  for (const Footprint* f : {&a, &b}) {
    for (int k = 0; k < 2; ++k) {
      const double ang = f->yaw + k * geom::kPi / 2;
      const double ax = std::cos(ang), ay = std::sin(ang);
      auto radius = [&](const Footprint& g) {
        const double c = std::cos(g.yaw), s = std::sin(g.yaw);
        return g.hx * std::fabs(c * ax + s * ay) + g.hy * std::fabs(-s * ax + c * ay);
      };
      const double d = std::fabs((b.cx - a.cx) * ax + (b.cy - a.cy) * ay);
      best = std::max(best, d - radius(a) - radius(b));
    }
  }
  return best;
}

double uniform(Rng& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// Uniform over the region's area.
std::array<double, 2> sample_region(const ReachableRegion& r, Rng& rng) {
  const double rad = std::sqrt(uniform(rng, r.r_min * r.r_min, r.r_max * r.r_max));
  const double az = uniform(rng, -r.azimuth_max, r.azimuth_max);
  return {rad * std::cos(az), rad * std::sin(az)};
}

// An offset in cells: training within +-jitter of the node, evaluation at a
// magnitude in [0.35, 0.5] (between training positions, never on one).
double cell_offset(SceneKind kind, double jitter, Rng& rng) {
  if (kind == SceneKind::kTraining) return uniform(rng, -jitter, jitter);
  const double m = uniform(rng, 0.35, 0.5);
  return std::bernoulli_distribution(0.5)(rng) ? m : -m;
}

struct Placement {
  double x, y, yaw;
};

Placement sample_placement(const TrainingGrid& g, const ReachableRegion& region, SceneKind kind,
                           Rng& rng) {
  const auto p = sample_region(region, rng);
  const double nx = g.origin_x + std::round((p[0] - g.origin_x) / g.cell_m) * g.cell_m;
  const double ny = g.origin_y + std::round((p[1] - g.origin_y) / g.cell_m) * g.cell_m;
  const double yaw_node = std::round(uniform(rng, -geom::kPi, geom::kPi) / g.yaw_cell_rad) *
                          g.yaw_cell_rad;
  const SceneKind k = kind == SceneKind::kTraining ? kind : SceneKind::kInterior;
  return {nx + cell_offset(k, g.jitter_fraction, rng) * g.cell_m,
          ny + cell_offset(k, g.jitter_fraction, rng) * g.cell_m,
          geom::wrap_pi(yaw_node + cell_offset(k, g.jitter_fraction, rng) * g.yaw_cell_rad)};
}

// Distance from a point to the region's boundary (positive inside).
double boundary_distance(const ReachableRegion& r, double x, double y) {
  const double rad = std::hypot(x, y);
  const double az = std::fabs(std::atan2(y, x));
  return std::min({rad - r.r_min, r.r_max - rad, rad * std::sin(r.azimuth_max - az)});
}

bool reachable(const sim::SceneSpec& s, const ReachableRegion& region) {
  for (const auto& b : s.blocks)
    if (!region.contains(b.position[0], b.position[1])) return false;
  const ReachableRegion goals = goal_region(s.task);
  for (const Pose& g : goal_poses(s))
    if (!goals.contains(g.position.x, g.position.y)) return false;
  return true;
}

bool clear(const sim::SceneSpec& s, double clearance, const std::vector<int>& contact) {
  const int n = static_cast<int>(s.blocks.size());
  for (int a = -1; a < n; ++a)
    for (int b = a + 1; b < n; ++b) {
      const bool touching_pair =
          std::find(contact.begin(), contact.end(), a) != contact.end() ||
          std::find(contact.begin(), contact.end(), b) != contact.end();
      // A contact-placed object may touch (gap 0) but never overlap.
      const double need = touching_pair ? -1e-6 : clearance;
      if (separation(footprint_of(s, a), footprint_of(s, b)) < need) return false;
    }
  return true;
}

sim::SceneSpec empty_scene(sim::Task task, sim::Colours colours, std::uint64_t seed) {
  sim::SceneSpec s;
  s.task = task;
  s.colours = colours;
  s.seed = seed;
  s.pad.size = pad_size(task);
  s.instruction = instruction(task);
  const int n = sim::block_count(task);
  for (int i = 0; i < n; ++i) {
    sim::BlockSpec b;
    b.name = "block" + std::to_string(i);
    b.position[2] = kHalfEdgeM;
    b.rgb = block_colour(colours, i);
    s.blocks.push_back(b);
  }
  return s;
}

// Moves object `mover` (block index or -1 = pad) against a face of `anchor`,
// face to face and aligned, at a random position along that face.
void place_touching(sim::SceneSpec& s, int mover, int anchor, Rng& rng) {
  const Footprint a = footprint_of(s, anchor);
  const Footprint m = footprint_of(s, mover);
  const int face = std::uniform_int_distribution<int>(0, 3)(rng);
  const double ang = a.yaw + face * geom::kPi / 2;
  const bool along_x = face % 2 == 0;
  const double reach_a = along_x ? a.hx : a.hy;
  const double reach_m = along_x ? m.hx : m.hy;  // the mover shares the anchor's yaw
  const double lateral_room = std::max(0.0, (along_x ? a.hy : a.hx) - 0.01);
  const double lateral = uniform(rng, -lateral_room, lateral_room);
  const double nx = std::cos(ang), ny = std::sin(ang);
  const double x = a.cx + nx * (reach_a + reach_m) - ny * lateral;
  const double y = a.cy + ny * (reach_a + reach_m) + nx * lateral;
  if (mover < 0) {
    s.pad.position = {x, y};
    s.pad.yaw = a.yaw;
  } else {
    s.blocks[mover].position[0] = x;
    s.blocks[mover].position[1] = y;
    s.blocks[mover].yaw = a.yaw;
  }
}

GeneratedScene generate(sim::Task task, sim::Colours colours, std::uint64_t seed, SceneKind kind,
                        const RandomiseOptions& opt) {
  Rng rng = make_rng(seed, "scene");
  const TrainingGrid& g = opt.grid;
  for (int attempt = 0; attempt < opt.max_attempts; ++attempt) {
    GeneratedScene out;
    out.kind = kind;
    out.spec = empty_scene(task, colours, seed);
    sim::SceneSpec& s = out.spec;
    const Placement pad = sample_placement(g, goal_region(task), kind, rng);
    s.pad.position = {pad.x, pad.y};
    s.pad.yaw = left_first_pad_yaw(task, pad.x, pad.y, pad.yaw);
    for (auto& b : s.blocks) {
      const Placement p = sample_placement(g, g.region, kind, rng);
      b.position = {p.x, p.y, kHalfEdgeM};
      b.yaw = p.yaw;
    }
    const int n = static_cast<int>(s.blocks.size());
    if (kind == SceneKind::kNearEdge) {
      // One object (a block or the pad's goals) within 2 cm of the boundary.
      const int who = std::uniform_int_distribution<int>(-1, n - 1)(rng);
      double d;
      if (who < 0) {
        d = 1e9;
        for (const Pose& gp : goal_poses(s))
          d = std::min(d, boundary_distance(goal_region(task), gp.position.x, gp.position.y));
      } else {
        d = boundary_distance(g.region, s.blocks[who].position[0], s.blocks[who].position[1]);
      }
      if (d > 0.02) continue;
    } else if (kind == SceneKind::kTouching) {
      // A block against the pad's side or against another block.
      const int mover = std::uniform_int_distribution<int>(0, n - 1)(rng);
      int anchor = -1;
      if (n > 1 && std::bernoulli_distribution(0.5)(rng)) {
        anchor = std::uniform_int_distribution<int>(0, n - 2)(rng);
        if (anchor >= mover) ++anchor;
      }
      place_touching(s, mover, anchor, rng);
      out.placed_by_contact = {mover};
    }
    if (!reachable(s, g.region)) continue;
    if (!clear(s, opt.clearance_m, out.placed_by_contact)) continue;
    return out;
  }
  throw std::runtime_error("scene randomisation: no valid " + std::string(to_string(kind)) +
                           " scene for task " + sim::to_string(task) + " after " +
                           std::to_string(opt.max_attempts) + " attempts (seed " +
                           std::to_string(seed) + ")");
}

}  // namespace

std::array<double, 2> TrainingGrid::cell_fraction(double x, double y) const {
  auto f = [this](double v, double o) {
    const double t = (v - o) / cell_m;
    return t - std::round(t);
  };
  return {f(x, origin_x), f(y, origin_y)};
}

double TrainingGrid::yaw_cell_fraction(double yaw) const {
  const double t = yaw / yaw_cell_rad;
  return t - std::round(t);
}

const char* to_string(SceneKind kind) {
  switch (kind) {
    case SceneKind::kTraining: return "training";
    case SceneKind::kInterior: return "interior";
    case SceneKind::kNearEdge: return "near-edge";
    case SceneKind::kTouching: return "touching";
  }
  return "?";
}

SceneKind scene_kind_from_string(const std::string& name) {
  for (SceneKind k : {SceneKind::kTraining, SceneKind::kInterior, SceneKind::kNearEdge,
                      SceneKind::kTouching})
    if (name == to_string(k)) return k;
  throw std::invalid_argument("unknown scene kind '" + name +
                              "' (expected training, interior, near-edge or touching)");
}

std::array<float, 3> block_colour(sim::Colours colours, int block_index) {
  if (colours == sim::Colours::kMono) return {0.80f, 0.52f, 0.22f};
  static constexpr std::array<std::array<float, 3>, 6> kPalette = {{{0.85f, 0.15f, 0.15f},
                                                                    {0.15f, 0.35f, 0.85f},
                                                                    {0.15f, 0.70f, 0.25f},
                                                                    {0.90f, 0.80f, 0.15f},
                                                                    {0.60f, 0.25f, 0.75f},
                                                                    {0.95f, 0.50f, 0.10f}}};
  return kPalette[static_cast<std::size_t>(block_index) % kPalette.size()];
}

GeneratedScene random_scene(sim::Task task, sim::Colours colours, std::uint64_t seed,
                            const RandomiseOptions& options) {
  return generate(task, colours, seed, SceneKind::kTraining, options);
}

std::vector<GeneratedScene> evaluation_scenes(sim::Task task, sim::Colours colours, int count,
                                              std::uint64_t seed,
                                              const RandomiseOptions& options) {
  if (count < 0) throw std::invalid_argument("evaluation_scenes: count must be >= 0");
  std::vector<GeneratedScene> out;
  for (int i = 0; i < count; ++i) {
    const SceneKind kind = i % 4 == 1   ? SceneKind::kNearEdge
                           : i % 4 == 3 ? SceneKind::kTouching
                                        : SceneKind::kInterior;
    out.push_back(generate(task, colours, derive_seed(seed, "eval/" + std::to_string(i)), kind,
                           options));
  }
  return out;
}

double footprint_gap(const sim::SceneSpec& scene, int a, int b) {
  return separation(footprint_of(scene, a), footprint_of(scene, b));
}

bool objects_overlap(const sim::SceneSpec& scene, double tolerance_m) {
  const int n = static_cast<int>(scene.blocks.size());
  for (int a = -1; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      if (footprint_gap(scene, a, b) < -tolerance_m) return true;
  return false;
}

Pose random_free_block_pose(const sim::SceneSpec& scene, int moving_block, Rng& rng,
                            const RandomiseOptions& options) {
  sim::SceneSpec s = scene;
  const int n = static_cast<int>(s.blocks.size());
  for (int attempt = 0; attempt < options.max_attempts; ++attempt) {
    const auto p = sample_region(options.grid.region, rng);
    if (!options.grid.region.contains(p[0], p[1], 0.01)) continue;
    s.blocks[moving_block].position = {p[0], p[1], kHalfEdgeM};
    s.blocks[moving_block].yaw = uniform(rng, -geom::kPi, geom::kPi);
    bool ok = true;
    for (int o = -1; o < n && ok; ++o)
      if (o != moving_block && separation(footprint_of(s, moving_block), footprint_of(s, o)) <
                                   2 * options.clearance_m)
        ok = false;
    if (ok) return pose_from_xyz_yaw(p[0], p[1], kHalfEdgeM, s.blocks[moving_block].yaw);
  }
  throw std::runtime_error("no free table pose for " + scene.blocks.at(moving_block).name +
                           " after " + std::to_string(options.max_attempts) + " attempts");
}

}  // namespace clap::tasks
