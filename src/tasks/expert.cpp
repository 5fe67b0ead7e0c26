#include "clap/tasks/expert.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/sim_robot.h"
#include "clap/tasks/scene_random.h"
#include "geometry.h"

namespace clap::tasks {
namespace {

constexpr double kDt = kControlPeriodS;

// Minimum-jerk time scaling: s(0) = 0, s(1) = 1, zero velocity and
// acceleration at both ends.
double min_jerk(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
}

double cup_yaw(const kinematics::Transform& t) {
  // top_down_pose(): the tool z axis points along the yaw in the table plane.
  const Vec3 z = t.axis_z();
  return std::atan2(z.y, z.x);
}

CupWaypoint lerp(const CupWaypoint& a, const CupWaypoint& b, double s) {
  return {a.r + (b.r - a.r) * s, a.azimuth + (b.azimuth - a.azimuth) * s, a.z + (b.z - a.z) * s,
          a.yaw_offset + (b.yaw_offset - a.yaw_offset) * s};
}

double xy_distance(const Vec3& a, double x, double y) { return std::hypot(a.x - x, a.y - y); }

// The set-down: the descent goes this far past the support, so that the
// compliant hold gives way and the block sits flat; the horizontal move that
// aligns the block over it at the hover takes this long.
constexpr double kPlaceOvershootM = 0.002;
constexpr double kPlaceAlignS = 0.4;

}  // namespace

const char* to_string(ExpertPhase p) {
  switch (p) {
    case ExpertPhase::kApproach: return "approach";
    case ExpertPhase::kDescend: return "descend";
    case ExpertPhase::kPress: return "press";
    case ExpertPhase::kWaitSeal: return "wait-seal";
    case ExpertPhase::kRetryLift: return "retry-lift";
    case ExpertPhase::kLift: return "lift";
    case ExpertPhase::kTransport: return "transport";
    case ExpertPhase::kHover: return "hover";
    case ExpertPhase::kPlaceDescend: return "place-descend";
    case ExpertPhase::kRelease: return "release";
    case ExpertPhase::kRetreat: return "retreat";
    case ExpertPhase::kHome: return "home";
    case ExpertPhase::kDone: return "done";
  }
  return "?";
}

Vec3 CupWaypoint::position() const { return {r * std::cos(azimuth), r * std::sin(azimuth), z}; }

CupWaypoint CupWaypoint::at(double x, double y, double z, double yaw) {
  CupWaypoint w;
  w.r = std::hypot(x, y);
  w.azimuth = std::atan2(y, x);
  w.z = z;
  w.yaw_offset = geom::wrap_pi(yaw - w.azimuth);
  return w;
}

ScriptedExpert::ScriptedExpert(const sim::SimRobot& robot, ExpertConfig config,
                               std::shared_ptr<ExpertPerturbation> perturbation)
    : robot_(robot), config_(config), perturbation_(std::move(perturbation)) {
  const int blocks = static_cast<int>(robot_.scene().blocks.size());
  if (config_.first_block >= blocks || config_.first_block < -1)
    throw std::invalid_argument("ScriptedExpert: first_block " + std::to_string(config_.first_block) +
                                " is not a block of the scene (" + std::to_string(blocks) + " blocks)");
  if ((config_.first_block >= 0 || config_.first_slot >= 0) && robot_.scene().colours != sim::Colours::kMono)
    throw std::invalid_argument("ScriptedExpert: first_block and first_slot need a monochromatic scene (each coloured block has its slot)");
  const auto slots = goal_slots(robot_.scene().task);
  std::vector<bool> block_built(static_cast<std::size_t>(blocks), false), slot_built(slots.size(), false);
  if (!config_.built.empty() && config_.mode != ExpertMode::kAssemble)
    throw std::invalid_argument("ScriptedExpert: a built structure to go on from needs assembly");
  for (const FilledSlot& f : config_.built) {
    const std::string what = "ScriptedExpert: built block " + std::to_string(f.block) + " in slot " + std::to_string(f.slot);
    if (f.block < 0 || f.block >= blocks || f.slot < 0 || f.slot >= static_cast<int>(slots.size()))
      throw std::invalid_argument(what + " is not a block and slot of the scene");
    if (block_built[static_cast<std::size_t>(f.block)] || slot_built[static_cast<std::size_t>(f.slot)])
      throw std::invalid_argument(what + ": the block or the slot is listed twice");
    const int support = slots[static_cast<std::size_t>(f.slot)].support;
    if (support >= 0 && !slot_built[static_cast<std::size_t>(support)])
      throw std::invalid_argument(what + ": its support, slot " + std::to_string(support) + ", is not built before it");
    if (robot_.scene().colours != sim::Colours::kMono && f.block != f.slot)
      throw std::invalid_argument(what + ": in a polychromatic scene each block has its own slot");
    block_built[static_cast<std::size_t>(f.block)] = slot_built[static_cast<std::size_t>(f.slot)] = true;
  }
  if (config_.first_block >= 0 && block_built[static_cast<std::size_t>(config_.first_block)])
    throw std::invalid_argument("ScriptedExpert: first_block " + std::to_string(config_.first_block) + " is built already");
  if (config_.first_slot >= static_cast<int>(slots.size()) || config_.first_slot < -1)
    throw std::invalid_argument("ScriptedExpert: first_slot " + std::to_string(config_.first_slot) +
                                " is not a slot of the task");
  if (config_.first_slot >= 0) {
    const auto fs = static_cast<std::size_t>(config_.first_slot);
    const int support = slots[fs].support;
    if (slot_built[fs] || (support >= 0 && !slot_built[static_cast<std::size_t>(support)]))
      throw std::invalid_argument("ScriptedExpert: first_slot " + std::to_string(config_.first_slot) +
                                  (slot_built[fs] ? std::string(" is built already")
                                                  : " rests on slot " + std::to_string(support) +
                                                        ", which is not built (it must rest on the pad or on a built "
                                                        "slot)"));
  }
  reset();
}

ScriptedExpert::~ScriptedExpert() = default;

policy::PolicyInfo ScriptedExpert::info() const {
  policy::PolicyInfo i;
  i.name = "expert";
  i.variant = config_.mode == ExpertMode::kAssemble ? "assemble" : "disassemble";
  i.semantics = policy::StateSemantics::kPressure;
  return i;
}

void ScriptedExpert::reset() {
  rng_ = make_rng(derive_seed(config_.seed, "expert"), std::to_string(robot_.scene().seed));
  pending_.clear();
  ticks_.clear();
  segments_.clear();
  next_segment_id_ = 0;
  chunk_start_time_ = -1.0;
  order_pos_ = static_cast<int>(config_.built.size());
  attempts_ = 0;
  attempts_total_ = 0;
  gave_up_ = false;
  finished_ = false;
  last_suction_ = SuctionCode::kRelease;
  carry_from_handover_ = false;
  table_targets_.assign(robot_.scene().blocks.size(), Pose{});
  // Drawn from their own stream, so that the plan's other draws do not move
  // with the error's size.
  Rng seen = make_rng(derive_seed(config_.seed, "expert-perception"), std::to_string(robot_.scene().seed));
  std::normal_distribution<double> off(0.0, 1.0);
  const double sigma = config_.perception_error_m;
  block_errors_.assign(robot_.scene().blocks.size(), Vec3{});
  for (Vec3& e : block_errors_) e = {sigma * off(seen), sigma * off(seen), 0.0};
  goal_error_ = {sigma * off(seen), sigma * off(seen), 0.0};
}

Pose ScriptedExpert::seen_block_pose(int block) const {
  Pose p = robot_.block_pose(block);
  const Vec3& e = block_errors_[static_cast<std::size_t>(block)];
  p.position.x += e.x;
  p.position.y += e.y;
  return p;
}

Vec3 ScriptedExpert::side_approach_offset(int block, int slot_index, const Vec3& at) const {
  if (config_.side_approach_m <= 0.0) return {};
  const GoalSlot slot = goal_slots(robot_.scene().task)[static_cast<std::size_t>(slot_index)];
  if (slot.side_neighbour < 0 || slot.layer != 0) return {};
  const Vec3 beside = goal_poses(robot_.scene())[static_cast<std::size_t>(slot.side_neighbour)].position;
  const auto poses = robot_.block_poses();
  const bool standing = std::any_of(poses.begin(), poses.end(), [&](const Pose& p) {
    return &p - poses.data() != block && geom::dist(p.position, beside) < kSlotCaptureM;
  });
  return standing ? geom::horizontal_step_away(beside, at, config_.side_approach_m) : Vec3{};
}

namespace {
// `listed`, then `first` (if >= 0 and not listed), then 0..n-1 as not listed yet.
std::vector<int> listed_then_first_then_rest(std::vector<int> listed, int first, int n) {
  const auto has = [&](int i) { return std::find(listed.begin(), listed.end(), i) != listed.end(); };
  if (first >= 0 && !has(first)) listed.push_back(first);
  for (int i = 0; i < n; ++i)
    if (!has(i)) listed.push_back(i);
  return listed;
}
}  // namespace

std::vector<int> ScriptedExpert::order() const {
  const int n = static_cast<int>(robot_.scene().blocks.size());
  // Disassembly strictly inverts the stacking order (Sec. III-D).
  if (config_.mode == ExpertMode::kDisassemble) {
    std::vector<int> o = listed_then_first_then_rest({}, -1, n);
    std::reverse(o.begin(), o.end());
    return o;
  }
  std::vector<int> built;
  for (const FilledSlot& f : config_.built) built.push_back(f.block);
  return listed_then_first_then_rest(std::move(built), config_.first_block, n);
}

std::vector<int> ScriptedExpert::slot_order() const {
  std::vector<int> built;
  for (const FilledSlot& f : config_.built) built.push_back(f.slot);
  return listed_then_first_then_rest(std::move(built), config_.first_slot,
                                     static_cast<int>(goal_slots(robot_.scene().task).size()));
}

int ScriptedExpert::slot_of(int block) const {
  const auto o = order();
  const auto position = static_cast<std::size_t>(std::find(o.begin(), o.end(), block) - o.begin());
  return slot_order()[position];
}

ExpertPhase ScriptedExpert::phase() const {
  if (!ticks_.empty()) return ticks_.front().phase;
  if (finished_) return ExpertPhase::kDone;
  return segments_.empty() ? ExpertPhase::kApproach : segments_.back().phase;
}

ExpertPhase ScriptedExpert::chunk_phase(int i) const {
  if (i >= 0 && i < static_cast<int>(ticks_.size())) return ticks_[static_cast<std::size_t>(i)].phase;
  if (finished_) return ExpertPhase::kDone;
  return segments_.empty() ? ExpertPhase::kApproach : segments_.back().phase;
}

int ScriptedExpert::current_block() const {
  if (!ticks_.empty()) return ticks_.front().block;
  return segments_.empty() || finished_ ? -1 : segments_.back().block;
}

std::vector<ExpertSegment> ScriptedExpert::plan() const {
  std::vector<ExpertSegment> out;
  int last = -1;
  for (const Tick& t : ticks_)
    if (t.segment_id != last) {
      out.push_back(segments_[static_cast<std::size_t>(t.segment_id)]);
      last = t.segment_id;
    }
  return out;
}

double ScriptedExpert::seg_ticks(const CupWaypoint& a, const CupWaypoint& b) const {
  const double d = geom::dist(a.position(), b.position()) +
                   0.1 * std::fabs(b.yaw() - a.yaw());  // a radian of wrist turn ~ 10 cm
  return std::max(config_.min_segment_s, d / config_.speed_m_s) / kDt;
}

void ScriptedExpert::push(ExpertSegment s) {
  if (perturbation_) perturbation_->on_segment(s, rng_);
  s.ticks = std::max(1, s.ticks);
  const int id = next_segment_id_++;
  segments_.push_back(s);
  solve_segment(s, id);
  if (!s.joint_space) last_wp_ = s.to;
}

void ScriptedExpert::solve_segment(const ExpertSegment& s, int id) {
  const JointVector q_start = last_q_;
  for (int k = 1; k <= s.ticks; ++k) {
    const double u = min_jerk(static_cast<double>(k) / s.ticks);
    JointVector q;
    if (s.joint_space) {
      for (int j = 0; j < kNumArmJoints; ++j) q[j] = q_start[j] + (s.q_to[j] - q_start[j]) * u;
    } else {
      const CupWaypoint w = lerp(s.from, s.to, u);
      const Vec3 p = w.position();
      const auto target = kinematics::top_down_pose(p.x, p.y, p.z, w.yaw());
      kinematics::IkOptions opt;
      opt.tool = robot_.config().tool;
      opt.restarts = 0;
      opt.max_iterations = 60;
      kinematics::IkResult res = kinematics::inverse_kinematics(target, last_q_, opt);
      if (!res.success) {
        opt.restarts = 6;
        opt.max_iterations = 200;
        opt.seed = static_cast<std::uint64_t>(id * 1000 + k);
        res = kinematics::inverse_kinematics(target, last_q_, opt);
      }
      q = res.q;
    }
    robot::Action a;
    a.q_target = q;
    a.suction = s.suction;
    last_q_ = q;
    if (perturbation_) perturbation_->on_tick(a, s.phase, rng_);
    ticks_.push_back({a, s.phase, s.block, id});
  }
  last_suction_ = s.suction;
}

CupWaypoint ScriptedExpert::last_waypoint() const { return last_wp_; }

Pose ScriptedExpert::goal_of(int block) const {
  if (config_.mode == ExpertMode::kDisassemble) return table_targets_[block];
  const auto slots = goal_slots(robot_.scene().task);
  const int s = slot_of(block);
  const GoalSlot& slot = slots[static_cast<std::size_t>(s)];
  if (slot.support >= 0) {
    // On a block: align to the block actually there, not to where it should be.
    const auto filled = slot_order();
    const auto position = std::find(filled.begin(), filled.end(), slot.support) - filled.begin();
    const Pose under = seen_block_pose(order()[static_cast<std::size_t>(position)]);
    return pose_from_xyz_yaw(under.position.x, under.position.y,
                             under.position.z + sim::kBlockEdgeM, yaw_of(under));
  }
  const std::vector<Pose> goals = goal_poses(robot_.scene());
  Pose goal = goals[static_cast<std::size_t>(s)];
  if (slot.side_neighbour >= 0 && config_.side_gap_m > 0.0) {
    // Away from the slot beside, by half the gap (ExpertConfig::side_gap_m).
    const Vec3& beside = goals[static_cast<std::size_t>(slot.side_neighbour)].position;
    goal.position = geom::add(goal.position, geom::horizontal_step_away(beside, goal.position, 0.5 * config_.side_gap_m));
  }
  goal.position.x += goal_error_.x;
  goal.position.y += goal_error_.y;
  return goal;
}

void ScriptedExpert::start_block(int block, const JointVector& /*q_now*/) {
  attempts_ = 0;
  if (config_.mode == ExpertMode::kDisassemble) {
    // A free table pose, clear of every block where it stands now and of the
    // targets already chosen.
    sim::SceneSpec now = robot_.scene();
    const auto poses = robot_.block_poses();
    for (std::size_t i = 0; i < now.blocks.size(); ++i) {
      // A block already given a table target is (or will be) there.
      const Pose& p = table_targets_[i].position.z > 0 ? table_targets_[i] : poses[i];
      now.blocks[i].position = {p.position.x, p.position.y, p.position.z};
      now.blocks[i].yaw = yaw_of(p);
    }
    RandomiseOptions opt;
    opt.clearance_m = 0.02;
    table_targets_[block] = random_free_block_pose(now, block, rng_, opt);
  }
  plan_pick(block, last_waypoint(), true);
}

void ScriptedExpert::plan_pick(int block, const CupWaypoint& from, bool first_attempt) {
  ++attempts_;
  ++attempts_total_;
  const Pose b = seen_block_pose(block);
  const double top = b.position.z + kHalfEdgeM;
  double transit = std::max(kEmptyTransitZ, top + kHoverAboveTopM);
  if (first_attempt && attempts_total_ == 1 && config_.first_move_at_cup_height)
    transit = std::clamp(from.z, top + kHoverAboveTopM, transit);
  // The cup is round: any yaw seals; keep the wrist unturned, or turned ahead
  // by the yaw the block must turn (ExpertConfig::disassembly_turns_at_pick).
  CupWaypoint above = CupWaypoint::at(b.position.x, b.position.y, transit, 0.0);
  above.yaw_offset = 0.0;
  if (config_.mode == ExpertMode::kDisassemble && config_.disassembly_turns_at_pick) {
    // plan_after_seal() lets go with the cup at goal_yaw - (block yaw - cup
    // yaw), modulo 90 deg, nearest the goal's azimuth: pick with the cup at
    // the azimuth plus the block's residual and it lets go unturned.
    const Pose goal = goal_of(block);
    above.yaw_offset = symmetric_yaw_residual(yaw_of(goal) - std::atan2(goal.position.y, goal.position.x),
                                              yaw_of(b) - above.azimuth, 4);
  }
  // Press first, then suck (Sec. III-C): the descent ends just above the
  // face, the cup is pressed on it with the driver released, and suction is
  // commanded with the lip already on the face, so a seal that will form
  // does so within one or two control steps and eq. (9)'s N = 4 fires only
  // on a grasp that did not take. (The simulated line draws its seeded
  // seal failure once per contact, so resting on the face is fair.)
  CupWaypoint near_face = above;
  near_face.z = top + 0.0005;
  CupWaypoint pressed = above;
  pressed.z = top - config_.press_depth_m;

  if (first_attempt) {
    CupWaypoint up = from;
    if (up.z < transit - 1e-6) {
      up.z = transit;
      push({ExpertPhase::kApproach, block, from, up, false, {}, static_cast<int>(seg_ticks(from, up)),
            SuctionCode::kRelease, false});
    }
    push({ExpertPhase::kApproach, block, up, above, false, {},
          static_cast<int>(seg_ticks(up, above)), SuctionCode::kRelease, false});
    push({ExpertPhase::kDescend, block, above, near_face, false, {},
          static_cast<int>(seg_ticks(above, near_face)), SuctionCode::kRelease, false});
  } else {
    // A re-press: straight back over the face centre from where the retry lift ended.
    push({ExpertPhase::kDescend, block, from, near_face, false, {},
          static_cast<int>(std::max(0.3 / kDt, seg_ticks(from, near_face))), SuctionCode::kRelease,
          false});
  }
  push({ExpertPhase::kPress, block, near_face, pressed, false, {}, static_cast<int>(0.3 / kDt),
        SuctionCode::kRelease, false});
  push({ExpertPhase::kWaitSeal, block, pressed, pressed, false, {},
        static_cast<int>(config_.wait_seal_s / kDt), SuctionCode::kSuck, true});
}

void ScriptedExpert::plan_after_seal(int block) {
  const Pose b = seen_block_pose(block);
  const Pose tool = robot_.tool_pose();
  const kinematics::Transform tt = kinematics::from_pose(tool);
  const double yaw_tool = cup_yaw(tt);
  const double rel_yaw = yaw_of(b) - yaw_tool;  // held block's yaw in the cup's frame
  const double c = std::cos(-yaw_tool), s = std::sin(-yaw_tool);
  const double dx = b.position.x - tool.position.x, dy = b.position.y - tool.position.y;
  const double lx = c * dx - s * dy, ly = s * dx + c * dy;  // block centre offset, cup frame
  const double hang = tool.position.z - (b.position.z - kHalfEdgeM);  // lip to block bottom

  const Pose goal = goal_of(block);
  const double goal_azimuth = std::atan2(goal.position.y, goal.position.x);
  // Cup yaw that puts the block at the goal's yaw modulo 90 deg, the wrist's
  // turn kept within +-45 deg of the azimuth.
  double cup = yaw_of(goal) - rel_yaw;
  cup = goal_azimuth + symmetric_yaw_residual(goal_azimuth, cup, 4);
  const double cc = std::cos(cup), cs = std::sin(cup);
  double cup_x = goal.position.x - (cc * lx - cs * ly);
  double cup_y = goal.position.y - (cs * lx + cc * ly);
  if (config_.mode == ExpertMode::kAssemble) {
    // Come down outside the slot, away from a block standing beside it
    // (ExpertConfig::side_approach_m); plan_place() moves it in at the hover.
    const Vec3 out = side_approach_offset(block, slot_of(block), goal.position);
    cup_x += out.x;
    cup_y += out.y;
  }
  const double support_top = goal.position.z - kHalfEdgeM;
  const double hover_z = support_top + kPlaceHoverM + hang;
  double carry_z = std::max({kCarryTransitZ, tool.position.z + 0.015, hover_z});
  if (carry_from_handover_ && config_.first_move_at_cup_height) carry_z = std::max(hover_z, tool.position.z + 0.005);
  carry_from_handover_ = false;

  CupWaypoint start = CupWaypoint::at(tool.position.x, tool.position.y, tool.position.z, yaw_tool);
  if (config_.mode == ExpertMode::kDisassemble) {
    // Leave a first-layer slot with a block standing beside it outwards, low
    // (ExpertConfig::side_approach_m): up to the assembly's hover height,
    // then away from that block, then up. Reversed (eq. 8) it is the
    // assembly's approach from outside: down outside the slot, in at the
    // hover, down onto the pad. In a built structure block i stands in slot i.
    const Vec3 out = side_approach_offset(block, block, b.position);
    if (out.x != 0.0 || out.y != 0.0) {
      CupWaypoint clear = start;
      clear.z += kPlaceHoverM + kPlaceOvershootM;  // the assembly's last descent, undone
      push({ExpertPhase::kLift, block, start, clear, false, {},
            static_cast<int>(std::max(0.5 / kDt, seg_ticks(start, clear))), SuctionCode::kSuck, false});
      const Vec3 p = geom::add(clear.position(), out);
      CupWaypoint slid = CupWaypoint::at(p.x, p.y, p.z, clear.yaw());
      push({ExpertPhase::kLift, block, clear, slid, false, {}, static_cast<int>(kPlaceAlignS / kDt),
            SuctionCode::kSuck, false});
      start = slid;
    }
  }
  CupWaypoint lifted = start;
  lifted.z = carry_z;
  push({ExpertPhase::kLift, block, start, lifted, false, {},
        static_cast<int>(std::max(0.5 / kDt, seg_ticks(start, lifted))), SuctionCode::kSuck, false});

  CupWaypoint above_goal = CupWaypoint::at(cup_x, cup_y, carry_z, cup);

  // Detours around two-block stacks (the carried block's bottom is below
  // their tops). Beside a stack (leaving one, or placing next to one, P4's
  // last block) the carried block moves straight away from / towards it,
  // aligned, until the centres are 125 mm apart (two cubes at any yaw clear
  // each other beyond 2 x 56.6 mm); in between, the path keeps
  // detour_clearance_m (xy) from every stack, via one waypoint around a
  // stack where the direct path would not.
  std::vector<Vec3> stacks;
  const auto poses = robot_.block_poses();
  for (std::size_t i = 0; i < poses.size(); ++i)
    if (static_cast<int>(i) != block && poses[i].position.z > sim::kBlockEdgeM)
      stacks.push_back(poses[i].position);
  const double beside = sim::kBlockEdgeM + 0.02;  // centre distance of "next to a stack"
  auto step_away = [&](const CupWaypoint& w) {
    for (const Vec3& o : stacks) {
      const Vec3 p = w.position();
      const double d = xy_distance(p, o.x, o.y);
      if (d < beside && d > 1e-6) {
        const double ux = (p.x - o.x) / d, uy = (p.y - o.y) / d;
        const double out = 0.125 - d;
        return std::optional<CupWaypoint>(
            CupWaypoint::at(p.x + ux * out, p.y + uy * out, w.z, w.yaw()));
      }
    }
    return std::optional<CupWaypoint>();
  };
  auto leg_clear = [&](const CupWaypoint& a, const CupWaypoint& e) {
    for (const Vec3& o : stacks)
      for (int k = 0; k <= 40; ++k)
        if (xy_distance(lerp(a, e, k / 40.0).position(), o.x, o.y) < config_.detour_clearance_m)
          return false;
    return true;
  };
  std::vector<CupWaypoint> route{lifted};
  if (auto away = step_away(lifted)) route.push_back(*away);
  const std::optional<CupWaypoint> towards = step_away(above_goal);
  const CupWaypoint& leg_end = towards ? *towards : above_goal;
  if (!leg_clear(route.back(), leg_end)) {
    // Waypoints on rings around each stack, inside the band the arm reaches
    // at carrying height (a little wider than pick_region(): these are
    // passed at carry height only); one waypoint if any works, else two.
    std::vector<CupWaypoint> candidates;
    const double yaw_mid = lerp(route.back(), leg_end, 0.5).yaw();
    for (const Vec3& o : stacks)
      for (double ring : {0.15, 0.19, 0.23, 0.27})
        for (int k = 0; k < 16; ++k) {
          const double ang = k * geom::kPi / 8;
          const double vx = o.x + ring * std::cos(ang), vy = o.y + ring * std::sin(ang);
          const double r = std::hypot(vx, vy);
          // joint1 turns +-150 deg: waypoints may lie beyond the region's +-60 deg.
          if (r < 0.19 || r > 0.445 || std::fabs(std::atan2(vy, vx)) > 1.4) continue;
          candidates.push_back(CupWaypoint::at(vx, vy, carry_z, yaw_mid));
        }
    auto len = [](const CupWaypoint& a, const CupWaypoint& e) {
      return geom::dist(a.position(), e.position());
    };
    double best = std::numeric_limits<double>::infinity();
    std::vector<CupWaypoint> vias;
    for (const CupWaypoint& v : candidates)
      if (leg_clear(route.back(), v) && leg_clear(v, leg_end) &&
          len(route.back(), v) + len(v, leg_end) < best) {
        best = len(route.back(), v) + len(v, leg_end);
        vias = {v};
      }
    if (vias.empty()) {
      for (const CupWaypoint& v : candidates) {
        if (!leg_clear(route.back(), v)) continue;
        for (const CupWaypoint& w : candidates) {
          const double l = len(route.back(), v) + len(v, w) + len(w, leg_end);
          if (l < best && leg_clear(v, w) && leg_clear(w, leg_end)) {
            best = l;
            vias = {v, w};
          }
        }
      }
    }
    route.insert(route.end(), vias.begin(), vias.end());
  }
  if (towards) route.push_back(*towards);
  route.push_back(above_goal);
  for (std::size_t i = 1; i < route.size(); ++i)
    push({ExpertPhase::kTransport, block, route[i - 1], route[i], false, {},
          static_cast<int>(seg_ticks(route[i - 1], route[i])), SuctionCode::kSuck, false});
  CupWaypoint hover = above_goal;
  hover.z = hover_z;
  // Hover gate: down to just above the support, then let the block stop
  // swinging before the placement is corrected from its pose.
  push({ExpertPhase::kHover, block, above_goal, hover, false, {},
        static_cast<int>(std::max(0.6 / kDt, seg_ticks(above_goal, hover))), SuctionCode::kSuck,
        false});
  push({ExpertPhase::kHover, block, hover, hover, false, {}, static_cast<int>(0.3 / kDt),
        SuctionCode::kSuck, true});
}

void ScriptedExpert::plan_place(int block, const robot::Observation& /*obs*/) {
  // Correct from where the held block really is: turn about the block's
  // centre by its yaw residual, shift by its position error.
  const Pose b = seen_block_pose(block);
  const Pose tool = robot_.tool_pose();
  const double yaw_tool = cup_yaw(kinematics::from_pose(tool));
  const Pose goal = goal_of(block);
  const double dyaw = symmetric_yaw_residual(yaw_of(b), yaw_of(goal), 4);
  const double c = std::cos(dyaw), s = std::sin(dyaw);
  const double rx = tool.position.x - b.position.x, ry = tool.position.y - b.position.y;
  const double cup_x = goal.position.x + c * rx - s * ry;
  const double cup_y = goal.position.y + s * rx + c * ry;
  // Down until the block's bottom meets its support (a little further: the
  // compliant hold gives way and the block sits flat).
  const double cup_z = tool.position.z + (goal.position.z - b.position.z) - kPlaceOvershootM;

  const CupWaypoint from = last_waypoint();
  CupWaypoint aligned = CupWaypoint::at(cup_x, cup_y, from.z, yaw_tool + dyaw);
  CupWaypoint down = aligned;
  down.z = cup_z;
  if (geom::dist(from.position(), aligned.position()) > 5e-4 || std::fabs(dyaw) > 1e-3)
    push({ExpertPhase::kPlaceDescend, block, from, aligned, false, {}, static_cast<int>(kPlaceAlignS / kDt),
          SuctionCode::kSuck, false});
  push({ExpertPhase::kPlaceDescend, block, aligned, down, false, {},
        static_cast<int>(std::max(0.5 / kDt, seg_ticks(aligned, down))), SuctionCode::kSuck,
        false});
  push({ExpertPhase::kRelease, block, down, down, false, {},
        static_cast<int>(config_.release_s / kDt), SuctionCode::kRelease, false});
  CupWaypoint up = down;
  up.z = std::max(kEmptyTransitZ, down.z + kHoverAboveTopM);
  push({ExpertPhase::kRetreat, block, down, up, false, {}, static_cast<int>(seg_ticks(down, up)),
        SuctionCode::kRelease, false});
}

void ScriptedExpert::plan_next_or_home(const JointVector& q_now) {
  ++order_pos_;
  const auto o = order();
  if (order_pos_ < static_cast<int>(o.size())) {
    start_block(o[order_pos_], q_now);
    return;
  }
  ExpertSegment home;
  home.phase = ExpertPhase::kHome;
  home.joint_space = true;
  home.q_to = sim::home_joints();
  home.ticks = static_cast<int>(1.5 / kDt);
  home.suction = SuctionCode::kRelease;
  push(home);
  finished_ = true;
}

policy::ActionChunk ScriptedExpert::infer(const robot::Observation& obs) {
  // 1. Drop what the executor ran since the last chunk.
  if (chunk_start_time_ >= 0) {
    const long ran = std::lround((obs.time_s - chunk_start_time_) / kDt);
    for (long i = 0; i < ran && !ticks_.empty(); ++i) ticks_.pop_front();
  } else {
    // First call: start from where the arm is.
    last_q_ = obs.q;
    const auto t = kinematics::forward_kinematics(obs.q, kinematics::Frame::kTool, robot_.config().tool);
    last_wp_ = CupWaypoint::at(t.position.x, t.position.y, t.position.z, cup_yaw(t));
    const auto o = order();
    const auto pos = static_cast<std::size_t>(order_pos_);
    if (pos < o.size() && config_.mode == ExpertMode::kAssemble && robot_.held_block() == o[pos]) {
      attempts_ = attempts_total_ = 1;
      last_suction_ = SuctionCode::kSuck;
      carry_from_handover_ = true;
      plan_after_seal(o[pos]);
    } else if (pos < o.size()) {
      start_block(o[pos], obs.q);
    } else {
      --order_pos_;  // everything is built already: home
      plan_next_or_home(obs.q);
    }
  }

  // 2. Decide at the gates, from the pressure reading.
  const bool held = obs.contact.held();
  if (!finished_ && !gave_up_) {
    const ExpertPhase now = ticks_.empty() ? segments_.back().phase : ticks_.front().phase;
    const int block = ticks_.empty() ? segments_.back().block : ticks_.front().block;
    const bool in_gate = ticks_.empty() || (segments_[ticks_.front().segment_id].gate &&
                                            ticks_.back().segment_id == ticks_.front().segment_id);
    auto restart_from_here = [&](ExpertPhase phase, double rise) {
      ticks_.clear();
      last_q_ = obs.q;
      const auto t = kinematics::forward_kinematics(obs.q, kinematics::Frame::kTool,
                                                   robot_.config().tool);
      const CupWaypoint here = CupWaypoint::at(t.position.x, t.position.y, t.position.z, cup_yaw(t));
      last_wp_ = here;
      CupWaypoint up = here;
      up.z += rise;
      push({phase, block, here, up, false, {}, static_cast<int>(std::max(0.4 / kDt, seg_ticks(here, up))),
            SuctionCode::kRelease, false});
    };
    if (now == ExpertPhase::kWaitSeal || now == ExpertPhase::kPress) {
      if (held) {
        ticks_.clear();
        last_q_ = obs.q;
        plan_after_seal(block);
      } else if (in_gate && ticks_.empty()) {
        // No seal: lift clear of the face (breaking the latched leak), press again.
        if (attempts_ >= config_.max_grasp_attempts) {
          gave_up_ = true;
          restart_from_here(ExpertPhase::kRetryLift, 0.06);
          plan_next_or_home(obs.q);
        } else {
          restart_from_here(ExpertPhase::kRetryLift, 0.015);
          plan_pick(block, last_waypoint(), false);
        }
      }
    } else if ((now == ExpertPhase::kLift || now == ExpertPhase::kTransport ||
                now == ExpertPhase::kHover) &&
               !held && robot_.held_block() != block) {
      // Lost in transit (the pressure says so, and the block is not on the cup).
      restart_from_here(ExpertPhase::kRetryLift, 0.0);
      if (attempts_ >= config_.max_grasp_attempts) {
        gave_up_ = true;
        plan_next_or_home(obs.q);
      } else {
        plan_pick(block, last_waypoint(), true);
      }
    } else if (now == ExpertPhase::kHover && in_gate && ticks_.empty()) {
      plan_place(block, obs);
      plan_next_or_home(obs.q);
    }
  }

  // 3. The chunk: the next K planned ticks, held at the last target past the plan.
  policy::ActionChunk chunk;
  robot::Action hold;
  hold.q_target = last_q_;
  hold.suction = last_suction_;
  for (int i = 0; i < policy::kChunkSize; ++i)
    chunk.actions.push_back(i < static_cast<int>(ticks_.size()) ? ticks_[i].action : hold);
  chunk_start_time_ = obs.time_s;
  return chunk;
}

}  // namespace clap::tasks
