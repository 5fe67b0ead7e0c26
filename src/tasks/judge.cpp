#include "clap/tasks/judge.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "clap/tasks/task_layout.h"
#include "geometry.h"

namespace clap::tasks {
namespace {

using Quad = std::array<Vec3, 4>;

// The 4 of a cube's 8 corners that lie furthest along `dir` (a face's corners
// when the cube is upright; the most advanced ones otherwise).
Quad extreme_corners(const Pose& pose, const Vec3& dir) {
  auto c = cube_corners(pose);
  std::sort(c.begin(), c.end(),
            [&](const Vec3& a, const Vec3& b) { return geom::dot(a, dir) > geom::dot(b, dir); });
  return {c[0], c[1], c[2], c[3]};
}

// Bottleneck matching of two corner quads: the bijection with the smallest
// largest distance (24 permutations).
double quad_distance(const Quad& a, const Quad& b) {
  std::array<int, 4> p{0, 1, 2, 3};
  double best = std::numeric_limits<double>::infinity();
  do {
    double worst = 0;
    for (int i = 0; i < 4; ++i) worst = std::max(worst, geom::dist(a[i], b[p[i]]));
    best = std::min(best, worst);
  } while (std::next_permutation(p.begin(), p.end()));
  return best;
}

Vec3 pad_axis_x(const sim::SceneSpec& s) { return {std::cos(s.pad.yaw), std::sin(s.pad.yaw), 0}; }

// The goal footprint of a first-layer slot: the 4 bottom corners of the
// block's goal pose (the pad inset by 10 mm around P1's and P2's block).
Quad goal_bottom(const Pose& goal) { return extreme_corners(goal, {0, 0, -1}); }

// Point in the pad frame (x along the pad's first size entry).
std::array<double, 2> in_pad_frame(const sim::SceneSpec& s, const Vec3& p) {
  const double dx = p.x - s.pad.position[0], dy = p.y - s.pad.position[1];
  const double c = std::cos(s.pad.yaw), sn = std::sin(s.pad.yaw);
  return {c * dx + sn * dy, -sn * dx + c * dy};
}

double overhang_m(const sim::SceneSpec& s, const Pose& block) {
  double worst = 0;
  for (const Vec3& c : extreme_corners(block, {0, 0, -1})) {
    const auto p = in_pad_frame(s, c);
    worst = std::max({worst, std::fabs(p[0]) - s.pad.size[0] / 2,
                      std::fabs(p[1]) - s.pad.size[1] / 2});
  }
  return worst;
}

double slot_distance(const Pose& block, const Pose& goal) {
  return geom::dist(block.position, goal.position);
}

// Every slot has some block within kSlotCaptureM of it (identity ignored).
bool all_slots_occupied(const std::vector<Pose>& blocks, const std::vector<Pose>& goals) {
  for (const Pose& g : goals) {
    bool hit = false;
    for (const Pose& b : blocks) hit = hit || slot_distance(b, g) < kSlotCaptureM;
    if (!hit) return false;
  }
  return true;
}

double pad_error_m(const sim::SceneSpec& s, const std::vector<Pose>& blocks,
                   const std::vector<int>& assignment) {
  const auto slots = goal_slots(s.task);
  const auto goals = goal_poses(s);
  double worst = 0;
  for (std::size_t k = 0; k < slots.size(); ++k) {
    if (slots[k].layer != 0) continue;
    worst = std::max(worst, quad_distance(extreme_corners(blocks[assignment[k]], {0, 0, -1}),
                                          goal_bottom(goals[k])));
  }
  return worst;
}

}  // namespace

std::vector<FilledSlot> filled_slots(const sim::SceneSpec& scene, const std::vector<Pose>& blocks, int held) {
  if (blocks.size() != scene.blocks.size())
    throw std::invalid_argument("filled_slots: " + std::to_string(blocks.size()) + " block poses for a scene of " +
                                std::to_string(scene.blocks.size()));
  const auto slots = goal_slots(scene.task);
  const auto goals = goal_poses(scene);
  const bool mono = scene.colours == sim::Colours::kMono;
  std::vector<bool> used(blocks.size(), false);
  std::vector<bool> filled(slots.size(), false);
  std::vector<FilledSlot> out;
  for (std::size_t s = 0; s < slots.size(); ++s) {
    if (slots[s].support >= 0 && !filled[static_cast<std::size_t>(slots[s].support)]) continue;
    int best = -1;
    double best_d = kSlotCaptureM;
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      if (used[b] || static_cast<int>(b) == held || (!mono && b != static_cast<std::size_t>(slots[s].block))) continue;
      const double d = slot_distance(blocks[b], goals[s]);
      if (d < best_d) best = static_cast<int>(b), best_d = d;
    }
    if (best < 0) continue;
    used[static_cast<std::size_t>(best)] = true;
    filled[s] = true;
    out.push_back({best, static_cast<int>(s)});
  }
  return out;
}

double corner_tolerance_m(sim::Task task) {
  switch (task) {
    case sim::Task::kP1: return std::numeric_limits<double>::infinity();
    case sim::Task::kP2: return 0.020;  // a quarter of a block edge
    case sim::Task::kP4: return 0.040;  // half a block edge
  }
  return 0.0;
}

double corner_pair_error_m(const sim::SceneSpec& s, const std::vector<Pose>& blocks,
                           const std::vector<int>& assignment) {
  const auto slots = goal_slots(s.task);
  if (s.task == sim::Task::kP1) return pad_error_m(s, blocks, assignment);
  const Vec3 up{0, 0, 1}, down{0, 0, -1};
  const Vec3 ax = pad_axis_x(s);
  double worst = 0;
  for (std::size_t k = 0; k < slots.size(); ++k) {
    const Pose& b = blocks[assignment[k]];
    if (slots[k].support >= 0) {  // vertical pair: my bottom vs my support's top
      const Pose& under = blocks[assignment[slots[k].support]];
      worst = std::max(worst, quad_distance(extreme_corners(b, down), extreme_corners(under, up)));
    }
    const int nb = slots[k].side_neighbour;
    if (nb > static_cast<int>(k)) {  // side-by-side pair, counted once (left = lower index)
      const Pose& right = blocks[assignment[nb]];
      worst = std::max(worst, quad_distance(extreme_corners(b, ax),
                                            extreme_corners(right, geom::scale(ax, -1))));
    }
  }
  return worst;
}

Verdict judge_structure(const sim::SceneSpec& s, const std::vector<Pose>& withdrawn,
                        const std::vector<Pose>& settled) {
  const std::size_t n = s.blocks.size();
  if (withdrawn.size() != n || settled.size() != n)
    throw std::invalid_argument("judge_structure: expected " + std::to_string(n) +
                                " block poses before and after the settle, got " +
                                std::to_string(withdrawn.size()) + " and " +
                                std::to_string(settled.size()));
  const auto slots = goal_slots(s.task);
  if (slots.size() != n)
    throw std::invalid_argument("judge_structure: scene has " + std::to_string(n) +
                                " blocks but task " + sim::to_string(s.task) + " has " +
                                std::to_string(slots.size()) + " slots");
  Verdict v;
  std::vector<int> identity(n);
  std::iota(identity.begin(), identity.end(), 0);

  // The structure is judged on the settled poses (it must still stand).
  auto score = [&](const std::vector<int>& a) {
    return std::max(corner_pair_error_m(s, settled, a), pad_error_m(s, settled, a) * 1e-3);
  };
  // Best assignment: mono = any; poly = identity (but remember whether a
  // permutation fits, which is the W class).
  std::vector<int> best = identity, perm = identity;
  double best_score = score(identity);
  do {
    // Slot centres must be near their blocks for a permutation to count.
    const double sc = score(perm);
    if (sc < best_score - 1e-12) {
      best_score = sc;
      best = perm;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  v.assignment = s.colours == sim::Colours::kMono ? best : identity;

  const auto goals = goal_poses(s);
  if (s.colours == sim::Colours::kPoly && n >= 2 && best != identity) {
    // W only if the permuted blocks really sit in the slots (not a heap).
    bool permuted_in_slots = true;
    for (std::size_t k = 0; k < n; ++k)
      permuted_in_slots = permuted_in_slots && slot_distance(settled[best[k]], goals[k]) < kSlotCaptureM;
    bool identity_in_slots = true;
    for (std::size_t k = 0; k < n; ++k)
      identity_in_slots = identity_in_slots && slot_distance(settled[k], goals[k]) < kSlotCaptureM;
    v.order_correct = identity_in_slots || !permuted_in_slots;
  }

  v.error_mm = corner_pair_error_m(s, settled, v.assignment) * 1000.0;
  v.pad_corner_error_mm = pad_error_m(s, settled, v.assignment) * 1000.0;
  double over = 0;
  for (std::size_t k = 0; k < n; ++k)
    if (slots[k].layer == 0) over = std::max(over, overhang_m(s, settled[v.assignment[k]]));
  v.max_overhang_mm = std::max(0.0, over) * 1000.0;
  v.no_overhang = over <= kOverhangToleranceM;
  // Every layer-0 block must actually rest on the pad (not beside it on the table).
  for (std::size_t k = 0; k < n; ++k)
    if (slots[k].layer == 0 &&
        std::fabs(settled[v.assignment[k]].position.z - goals[k].position.z) > 0.01)
      v.no_overhang = false;

  double shift = 0, turn = 0;
  for (std::size_t i = 0; i < n; ++i) {
    shift = std::max(shift, geom::dist(withdrawn[i].position, settled[i].position));
    turn = std::max(turn, geom::rotation_angle_between(withdrawn[i].quat_wxyz, settled[i].quat_wxyz));
  }
  v.max_settle_shift_mm = shift * 1000.0;
  v.stands = shift < kStandShiftM && turn < kStandTurnRad;
  // All slots must be occupied: a P1 block left on the table is no success.
  const bool occupied = all_slots_occupied(settled, goals);
  v.within_tolerance = occupied && v.error_mm <= corner_tolerance_m(s.task) * 1000.0;
  v.success = v.no_overhang && v.stands && v.within_tolerance && v.order_correct;
  if (!occupied) v.reason = "a slot of the structure is empty";
  else if (!v.order_correct) v.reason = "blocks stacked in the wrong order";
  else if (!v.no_overhang) v.reason = "a first-layer block overhangs the pad or is off it";
  else if (!v.stands) v.reason = "the structure moved during the settle";
  else if (!v.within_tolerance) v.reason = "corner-pair distance beyond the tolerance";
  return v;
}

const char* to_string(FailureClass c) {
  switch (c) {
    case FailureClass::kNone: return "none";
    case FailureClass::kC: return "C";
    case FailureClass::kW: return "W";
    case FailureClass::kE: return "E";
    case FailureClass::kN: return "N";
    case FailureClass::kF: return "F";
  }
  return "?";
}

FailureClass classify_failure(const TrialRecord& r, const Verdict& v) {
  if (v.success) return FailureClass::kNone;
  const sim::SceneSpec& s = r.scene;
  const auto goals = goal_poses(s);
  const std::size_t n = s.blocks.size();
  const std::vector<Pose>& final_poses = !r.settled.empty() ? r.settled
                                         : !r.steps.empty() ? r.steps.back().blocks
                                                            : std::vector<Pose>{};
  if (final_poses.size() != n) return FailureClass::kF;
  const bool occupied = all_slots_occupied(final_poses, goals);

  // W: the structure is there but in the wrong order.
  if (occupied && !v.order_correct) return FailureClass::kW;

  // E: a block let go at its slot later moved while nothing held it.
  {
    std::vector<int> placed_at(n, -1);  // step index of the release at the slot
    for (std::size_t t = 1; t < r.steps.size(); ++t) {
      const TrialStep& prev = r.steps[t - 1];
      const TrialStep& cur = r.steps[t];
      if (prev.held_block >= 0 && cur.held_block != prev.held_block) {
        const int b = prev.held_block;
        const bool at_slot = slot_distance(cur.blocks[b], goals[b]) < kSlotCaptureM ||
                             (s.colours == sim::Colours::kMono &&
                              std::any_of(goals.begin(), goals.end(), [&](const Pose& g) {
                                return slot_distance(cur.blocks[b], g) < kSlotCaptureM;
                              }));
        placed_at[b] = at_slot ? static_cast<int>(t) : -1;
      }
      if (cur.held_block >= 0) placed_at[cur.held_block] = -1;  // picked up again: not a knock
    }
    for (std::size_t b = 0; b < n; ++b) {
      if (placed_at[b] < 0) continue;
      const Pose& at_release = r.steps[placed_at[b]].blocks[b];
      if (geom::dist(at_release.position, final_poses[b].position) > kKnockedM)
        return FailureClass::kE;
    }
  }

  // C: everything in its slot, but misaligned, rotated, overhanging or fallen.
  if (occupied) return FailureClass::kC;
  // Blocks released near a slot but rotated or over a boundary also count as C.
  for (std::size_t b = 0; b < n; ++b) {
    const double residual = std::fabs(
        symmetric_yaw_residual(yaw_of(final_poses[b]), s.pad.yaw, 4));
    const bool near_slot = std::any_of(goals.begin(), goals.end(), [&](const Pose& g) {
      return slot_distance(final_poses[b], g) < sim::kBlockEdgeM;
    });
    if (near_slot && (residual > kRotatedRad || tilt_of(final_poses[b]) > kRotatedRad))
      return FailureClass::kC;
  }

  // N / F need the trajectory: did the cup press on a block, and did it seal?
  bool ever_sealed = false, ever_near = false, missed_then_moved_on = false;
  int suck_near_unsealed_since = -1;
  for (std::size_t t = 0; t < r.steps.size(); ++t) {
    const TrialStep& st = r.steps[t];
    const bool sealed = st.regime == ContactRegime::kSealed;
    ever_sealed = ever_sealed || sealed;
    bool near = false;
    for (const Pose& b : st.blocks) {
      const Vec3 top{b.position.x, b.position.y, b.position.z + kHalfEdgeM};
      near = near || geom::dist(st.tool.position, top) < kNearBlockM;
    }
    ever_near = ever_near || near;
    if (st.suction == SuctionCode::kSuck && near && !sealed && suck_near_unsealed_since < 0)
      suck_near_unsealed_since = static_cast<int>(t);
    if (sealed) suck_near_unsealed_since = -1;
    // The cup left the block (no seal) with suction still commanded: carried on on nothing.
    if (suck_near_unsealed_since >= 0 && !near && st.suction == SuctionCode::kSuck && !sealed)
      missed_then_moved_on = true;
  }
  if (missed_then_moved_on && ever_near) return FailureClass::kN;
  if (!ever_sealed || !ever_near) return FailureClass::kF;
  return FailureClass::kF;
}

std::vector<SetDownGeometry> set_down_geometry(const TrialRecord& r) {
  std::vector<SetDownGeometry> set_downs;
  const std::vector<Pose> goals = goal_poses(r.scene);
  if (goals.empty()) return set_downs;
  for (std::size_t t = 1; t < r.steps.size(); ++t) {
    const TrialStep& before = r.steps[t - 1];
    const TrialStep& step = r.steps[t];
    if (before.held_block < 0 || step.held_block == before.held_block) continue;
    if (static_cast<std::size_t>(before.held_block) >= step.blocks.size()) continue;
    SetDownGeometry s;
    s.time_s = step.time_s;
    s.block = before.held_block;
    s.released = step.suction == SuctionCode::kRelease;
    const auto b = static_cast<std::size_t>(s.block);
    const Pose& block = step.blocks[b];
    const Vec3& centre = block.position;
    std::size_t grasp = t - 1;
    while (grasp > 0 && r.steps[grasp - 1].held_block == s.block) --grasp;
    const Pose& grasped = r.steps[grasp].blocks.size() > b ? r.steps[grasp].blocks[b] : block;
    // Summed tick by tick, so that a turn past +-180 deg is not folded back.
    for (std::size_t k = grasp + 1; k <= t; ++k) {
      if (r.steps[k - 1].blocks.size() <= b || r.steps[k].blocks.size() <= b) continue;
      const Pose& from = r.steps[k - 1].blocks[b];
      const Pose& to = r.steps[k].blocks[b];
      s.carry_turn_deg += geom::wrap_pi(yaw_of(to) - yaw_of(from)) * 180.0 / geom::kPi;
      s.carry_azimuth_deg += geom::wrap_pi(std::atan2(to.position.y, to.position.x) -
                                           std::atan2(from.position.y, from.position.x)) * 180.0 / geom::kPi;
    }
    double nearest = std::numeric_limits<double>::infinity();
    for (std::size_t slot = 0; slot < goals.size(); ++slot) {  // stacked slots share x, y: the nearest in 3-D
      const Pose& g = goals[slot];
      const double d = geom::dist(centre, g.position);
      if (d < nearest) {
        nearest = d;
        const double dx = centre.x - g.position.x, dy = centre.y - g.position.y;
        const double azimuth = std::atan2(g.position.y, g.position.x);
        const double pad_yaw = yaw_of(g);  // a slot is posed at the pad's yaw (goal_poses)
        s.slot = static_cast<int>(slot);
        s.lateral_mm = 1000.0 * std::hypot(dx, dy);
        s.radial_mm = 1000.0 * (dx * std::cos(azimuth) + dy * std::sin(azimuth));
        s.tangential_mm = 1000.0 * (-dx * std::sin(azimuth) + dy * std::cos(azimuth));
        s.along_pad_mm = 1000.0 * (dx * std::cos(pad_yaw) + dy * std::sin(pad_yaw));
        s.across_pad_mm = 1000.0 * (-dx * std::sin(pad_yaw) + dy * std::cos(pad_yaw));
        s.height_mm = 1000.0 * (centre.z - g.position.z);
        s.yaw_deg = std::fabs(symmetric_yaw_residual(yaw_of(block), yaw_of(g), 4)) * 180.0 / geom::kPi;
        s.grasp_yaw_deg = std::fabs(symmetric_yaw_residual(yaw_of(grasped), yaw_of(g), 4)) * 180.0 / geom::kPi;
      }
    }
    for (std::size_t k = t + 1; k < r.steps.size(); ++k) {
      if (r.steps[k].held_block != s.block) continue;
      if (r.steps[k].blocks.size() > b && geom::dist(r.steps[k].blocks[b].position, centre) < kTakenAgainM)
        s.taken_again_s = r.steps[k].time_s - s.time_s;
      break;
    }
    const double let_go_z = step.tool.position.z;
    for (std::size_t k = t + 1; k < r.steps.size() && r.steps[k].time_s - s.time_s <= kAfterLetGoS; ++k) {
      if (s.released && r.steps[k].suction == SuctionCode::kSuck) {
        s.suck_again_s = r.steps[k].time_s - s.time_s;
        break;
      }
      s.withdrawal_mm = std::max(s.withdrawal_mm, 1000.0 * (r.steps[k].tool.position.z - let_go_z));
    }
    const bool window_cut_short = r.steps.back().time_s < s.time_s + kAfterLetGoS - 1e-9;
    if (s.suck_again_s < 0 && window_cut_short) s.withdrawal_mm = -1.0;
    set_downs.push_back(s);
  }
  return set_downs;
}

const char* to_string(SlotLossCause c) {
  switch (c) {
    case SlotLossCause::kPickedUp: return "picked_up";
    case SlotLossCause::kSupportLost: return "support_lost";
    case SlotLossCause::kHeldBlock: return "held_block";
    case SlotLossCause::kCup: return "cup";
    case SlotLossCause::kOther: return "other";
  }
  return "?";
}

std::vector<SlotLoss> slot_losses(const TrialRecord& r) {
  std::vector<SlotLoss> losses;
  const std::vector<GoalSlot> slots = goal_slots(r.scene.task);
  const std::size_t blocks = r.scene.blocks.size();
  const auto filled_of = [&](const TrialStep& step) {
    return step.blocks.size() == blocks ? filled_slots(r.scene, step.blocks, step.held_block)
                                        : std::vector<FilledSlot>{};
  };
  const auto find_slot = [](const std::vector<FilledSlot>& filled, int slot) {
    return std::find_if(filled.begin(), filled.end(), [&](const FilledSlot& f) { return f.slot == slot; });
  };
  const auto look_back = static_cast<std::size_t>(std::lround(kSlotLossLookBackS * kControlHz));
  std::vector<FilledSlot> before = r.steps.empty() ? std::vector<FilledSlot>{} : filled_of(r.steps.front());
  for (std::size_t t = 1; t < r.steps.size(); ++t) {
    const TrialStep& step = r.steps[t];
    std::vector<FilledSlot> now = filled_of(step);
    for (const FilledSlot& was : before) {
      if (find_slot(now, was.slot) != now.end()) continue;
      SlotLoss loss;
      loss.time_s = step.time_s;
      loss.slot = was.slot;
      loss.block = was.block;
      const int support = slots[std::size_t(was.slot)].support;
      // The nearest the held block (or, holding none, the lip) came over the
      // look-back, and the first tick it was that near.
      struct Nearest {
        double distance = std::numeric_limits<double>::infinity();
        std::size_t tick = 0;
      } held_near, cup_near;
      // Where the thing came from and went to over that tick: the held block's
      // centre, or the lip.
      const auto point_of = [&](std::size_t k, bool held) -> const Vec3& {
        const TrialStep& s = r.steps[k];
        return held ? s.blocks[std::size_t(s.held_block)].position : s.tool.position;
      };
      for (std::size_t k = t > look_back ? t - look_back : 0; k <= t; ++k) {
        const TrialStep& s = r.steps[k];
        if (s.blocks.size() != blocks) continue;
        const Vec3& centre = s.blocks[std::size_t(was.block)].position;
        Nearest* nearest = s.held_block < 0 ? &cup_near : s.held_block != was.block ? &held_near : nullptr;
        if (!nearest) continue;
        const double d = geom::dist(point_of(k, s.held_block >= 0), centre);
        if (d < nearest->distance) *nearest = {d, k};
      }
      if (step.held_block == was.block) {
        loss.cause = SlotLossCause::kPickedUp;
      } else if (support >= 0 && find_slot(now, support) == now.end()) {
        loss.cause = SlotLossCause::kSupportLost;
      } else if (held_near.distance < kSlotLossNearM) {
        loss.cause = SlotLossCause::kHeldBlock;
      } else if (cup_near.distance < kSlotLossNearM) {
        loss.cause = SlotLossCause::kCup;
      }
      const bool held = loss.cause == SlotLossCause::kHeldBlock || held_near.distance <= cup_near.distance;
      const Nearest& nearest = held ? held_near : cup_near;
      if (std::isfinite(nearest.distance)) {
        const std::size_t k = nearest.tick;
        const Vec3& at = point_of(k, held);
        const Vec3& centre = r.steps[k].blocks[std::size_t(was.block)].position;
        loss.nearest_mm = 1000.0 * nearest.distance;
        loss.nearest_above_mm = 1000.0 * (at.z - centre.z);
        loss.nearest_aside_mm = 1000.0 * std::hypot(at.x - centre.x, at.y - centre.y);
        // The tick before must show the same thing (the same block held, or none).
        const bool moved_from = k > 0 && r.steps[k - 1].blocks.size() == blocks &&
                                r.steps[k - 1].held_block == r.steps[k].held_block;
        if (moved_from) {
          const Vec3& from = point_of(k - 1, held);
          const double dt = r.steps[k].time_s - r.steps[k - 1].time_s;
          if (dt > 0.0) {
            loss.nearest_vz_mm_s = 1000.0 * (at.z - from.z) / dt;
            loss.nearest_vxy_mm_s = 1000.0 * std::hypot(at.x - from.x, at.y - from.y) / dt;
          }
        }
      }
      losses.push_back(loss);
    }
    before = std::move(now);
  }
  return losses;
}

Vec3 top_face_centre(const Pose& block, Vec3* normal_out) {
  const geom::Mat3 rot = geom::quat_to_mat(block.quat_wxyz);
  Vec3 normal{0, 0, 1};
  double best = -2.0;
  for (const Vec3& local : {Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}}) {
    const Vec3 column = geom::rotate(rot, local);
    for (double sign : {1.0, -1.0}) {
      if (sign * column.z > best) best = sign * column.z, normal = geom::scale(column, sign);
    }
  }
  if (normal_out) *normal_out = normal;
  return geom::add(block.position, geom::scale(normal, kHalfEdgeM));
}

std::vector<PressGeometry> press_geometry(const TrialRecord& r) {
  std::vector<PressGeometry> presses;
  std::size_t previous_onset = 0;
  for (std::size_t t = 0; t < r.steps.size(); ++t) {
    const TrialStep& step = r.steps[t];
    const bool onset = step.suction == SuctionCode::kSuck &&
                       (t == 0 || r.steps[t - 1].suction != SuctionCode::kSuck);
    if (!onset || step.blocks.empty()) continue;
    PressGeometry press;
    press.time_s = step.time_s;
    double nearest = std::numeric_limits<double>::infinity();
    for (std::size_t b = 0; b < step.blocks.size(); ++b) {
      const double d = geom::dist(step.blocks[b].position, step.tool.position);
      if (d < nearest) nearest = d, press.block = static_cast<int>(b);
    }
    Vec3 normal;
    const Vec3 face_centre = top_face_centre(step.blocks[static_cast<std::size_t>(press.block)], &normal);
    // A point's offset from the face centre in the face plane; the lip's at tick k.
    const auto plane_offset = [&](const Vec3& p) {
      const Vec3 d = geom::sub(p, face_centre);
      return geom::sub(d, geom::scale(normal, geom::dot(d, normal)));
    };
    const auto in_plane = [&](std::size_t k) { return plane_offset(r.steps[k].tool.position); };
    const double height = geom::dot(geom::sub(step.tool.position, face_centre), normal);
    press.height_mm = 1000.0 * height;
    press.lateral_mm = 1000.0 * geom::norm(in_plane(t));
    press.lateral_commanded_mm = 1000.0 * geom::norm(plane_offset(step.commanded_tool.position));
    // The cup's axis is the tool frame's x, as in the flange body of sim/scene_mjcf.cpp;
    // either sense, only the angle to the face normal matters.
    const Vec3 cup_axis = geom::rotate(geom::quat_to_mat(step.tool.quat_wxyz), {1, 0, 0});
    const double c = std::clamp(std::fabs(geom::dot(cup_axis, normal)), 0.0, 1.0);
    press.tilt_deg = std::acos(c) * 180.0 / geom::kPi;
    double rise = height;
    for (std::size_t k = previous_onset; k < t; ++k)
      rise = std::max(rise, geom::dot(geom::sub(r.steps[k].tool.position, face_centre), normal));
    press.rise_mm = 1000.0 * rise;
    const auto tick_before = [&](double seconds) {
      std::size_t k = t;
      while (k > 0 && step.time_s - r.steps[k - 1].time_s <= seconds + 1e-9) --k;
      return k;
    };
    const std::size_t speed_from = tick_before(kPressApproachSpeedS);
    const double speed_dt = step.time_s - r.steps[speed_from].time_s;
    if (speed_dt > 0)
      press.lateral_speed_mm_s = 1000.0 * geom::norm(geom::sub(in_plane(t), in_plane(speed_from))) / speed_dt;
    press.lateral_before_mm = 1000.0 * geom::norm(in_plane(tick_before(kPressApproachLeadS)));
    previous_onset = t;
    press.lowest_mm = press.lowest_commanded_mm = std::numeric_limits<double>::infinity();
    for (std::size_t k = t; k < r.steps.size() && r.steps[k].suction == SuctionCode::kSuck; ++k) {
      const TrialStep& s = r.steps[k];
      press.pressed = press.pressed || s.pressed;
      const double h = geom::dot(geom::sub(s.tool.position, face_centre), normal);
      const double hc = geom::dot(geom::sub(s.commanded_tool.position, face_centre), normal);
      press.lowest_mm = std::min(press.lowest_mm, 1000.0 * h);
      press.lowest_commanded_mm = std::min(press.lowest_commanded_mm, 1000.0 * hc);
    }
    for (std::size_t k = t; k < r.steps.size() && r.steps[k].suction == SuctionCode::kSuck; ++k) {
      if (r.steps[k].held_block >= 0) {
        press.sealed = true;
        break;
      }
    }
    press.pressed = press.pressed || press.sealed;  // a seal needs a press
    presses.push_back(press);
  }
  return presses;
}

}  // namespace clap::tasks
