#include "clap/eval/aim_probe.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/runtime/chunk_executor.h"
#include "clap/sim/sim_robot.h"
#include "clap/tasks/judge.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/task_layout.h"
#include "clap/tasks/trial.h"

namespace clap::eval {

namespace {

Vec3 minus(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }

void keep_views(const robot::Observation& o, const AimProbeSpec& spec, AimProbeSample& s) {
  if (!spec.keep_views) return;
  s.head = o.third_person;
  s.fovea = o.fovea;
  s.wrist = o.wrist;
}

// The expert's hover `lead` frames before its first onset, and the face it pressed.
struct Hover {
  JointVector q{};
  Vec3 face_centre;
  int block = -1;
};

std::optional<Hover> expert_hover(const sim::SceneSpec& scene, const AimProbeSpec& spec) {
  tasks::ExpertTrialOptions options;
  options.sim = spec.sim;
  options.sim.image_width = options.sim.image_height = 0;  // the expert reads the simulator, not images
  options.sim.fovea_zoom = 0;
  // The hook runs after each tick: q_after[i] is the state tick i + 1 observed.
  std::vector<JointVector> q_after;
  std::optional<Hover> hover;
  bool sucking = false;
  tasks::run_expert_trial(scene, options, [&](const sim::SimRobot& robot, const tasks::ExpertTick& tick) {
    const int t = static_cast<int>(q_after.size());
    if (!hover && !sucking && tick.command == SuctionCode::kSuck && t - spec.lead >= 1) {
      // The top face whose centre is nearest the lip at the onset: the one pressed.
      double nearest = std::numeric_limits<double>::infinity();
      const auto blocks = robot.block_poses();
      for (std::size_t b = 0; b < blocks.size(); ++b) {
        const Vec3 c = tasks::top_face_centre(blocks[b]);
        const Vec3 d = minus(c, robot.tool_pose().position);
        const double r = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
        if (r < nearest)
          nearest = r, hover = Hover{q_after[static_cast<std::size_t>(t - spec.lead - 1)], c, static_cast<int>(b)};
      }
    }
    sucking = sucking || tick.command == SuctionCode::kSuck;  // the first onset only
    q_after.push_back(robot.q());
  });
  return hover;
}

// Blocks are cubes of this edge (tasks); a moved block whose centre comes
// closer than its diagonal to another's could overlap it.
bool clear_of_other_blocks(const sim::SimRobot& robot, int moved, const Vec3& centre) {
  const double diagonal = std::sqrt(2.0) * sim::kBlockEdgeM;
  const auto blocks = robot.block_poses();
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    if (static_cast<int>(b) == moved) continue;
    if (std::hypot(blocks[b].position.x - centre.x, blocks[b].position.y - centre.y) < diagonal) return false;
  }
  return true;
}

// The chunk's planned press from the arm at rest at q, relative to the
// pressed face's centre; `block_move` teleports that block first.
AimProbeSample plan_from(policy::Policy& policy, sim::SimRobot& robot, const JointVector& q, const Hover& hover,
                         const Vec3& block_move, const AimProbeSpec& spec) {
  robot.reset(q);
  if (block_move.x != 0 || block_move.y != 0) {
    Pose moved = robot.block_pose(hover.block);
    moved.position.x += block_move.x;
    moved.position.y += block_move.y;
    robot.set_block_pose(hover.block, moved);
  }
  robot::Action hold;
  hold.q_target = q;
  hold.suction = SuctionCode::kRelease;
  const int ticks = std::max(1, static_cast<int>(std::lround(spec.settle_s / kControlPeriodS)));
  for (int i = 0; i < ticks; ++i) robot.step(hold);
  const robot::Observation observation = robot.observe();
  policy.reset();
  const policy::ActionChunk chunk = policy.infer(observation);
  AimProbeSample s;
  keep_views(observation, spec, s);
  const Vec3 centre = tasks::top_face_centre(robot.block_pose(hover.block));
  s.face_shift = minus(centre, hover.face_centre);
  s.cup = minus(robot.tool_pose().position, centre);
  for (std::size_t k = 0; k < chunk.actions.size(); ++k) {
    if (chunk.actions[k].suction != SuctionCode::kSuck) continue;
    s.planned_press = true;
    s.press_step = static_cast<int>(k);
    const auto target = kinematics::forward_kinematics(chunk.actions[k].q_target, kinematics::Frame::kTool,
                                                       robot.config().tool);
    s.press = minus(target.position, centre);
    break;
  }
  return s;
}

// The expert's carry `lead` frames before its n-th release of a held block
// (AimProbeSpec::set_down): the actions it applied up to there (replayed,
// they bring the scene back to that tick), the block, the slot it let it go
// on and that slot's centre, and the pad's centre as the scene lays it.
struct SetDownHover {
  std::vector<robot::Action> lead_in;
  int block = -1;
  int slot_index = -1;
  Vec3 slot;
  Vec3 pad;
};

std::optional<SetDownHover> expert_set_down(const sim::SceneSpec& scene, const AimProbeSpec& spec) {
  tasks::ExpertTrialOptions options;
  options.sim = spec.sim;
  options.sim.image_width = options.sim.image_height = 0;  // physics only: replayed below with the cameras
  options.sim.fovea_zoom = 0;
  std::vector<robot::Action> applied;
  std::optional<SetDownHover> hover;
  int held = -1;      // the block held under suction on the tick before
  int releases = 0;   // of a held block, so far
  const std::vector<Pose> goals = tasks::goal_poses(scene);
  tasks::run_expert_trial(scene, options, [&](const sim::SimRobot& robot, const tasks::ExpertTick& tick) {
    const int t = static_cast<int>(applied.size());
    applied.push_back(robot.last_applied());
    if (held >= 0 && tick.command == SuctionCode::kRelease && ++releases == spec.set_down && t - spec.lead >= 1) {
      SetDownHover h;
      h.lead_in.assign(applied.begin(), applied.begin() + (t - spec.lead));
      h.block = held;
      h.pad = {scene.pad.position[0], scene.pad.position[1], 0.0};
      const Vec3 at = robot.block_pose(held).position;
      double nearest = std::numeric_limits<double>::infinity();
      for (std::size_t g = 0; g < goals.size(); ++g) {
        const double d = std::hypot(goals[g].position.x - at.x, goals[g].position.y - at.y) +
                         std::abs(goals[g].position.z - at.z);  // a stack's slots share x, y
        if (d < nearest) nearest = d, h.slot = goals[g].position, h.slot_index = static_cast<int>(g);
      }
      hover = std::move(h);
    }
    held = tick.command == SuctionCode::kSuck ? tick.held_block : -1;
  });
  return hover;
}

// Replays the expert's actions up to its carry; the blocks' centres there.
std::vector<Vec3> replay_to_carry(sim::SimRobot& robot, const SetDownHover& hover) {
  robot.reset();
  for (const robot::Action& a : hover.lead_in) robot.step(a);
  std::vector<Vec3> centres;
  for (const Pose& p : robot.block_poses()) centres.push_back(p.position);
  return centres;
}

// `p` (world) carried from the tool frame `from` into the tool frame `to`.
Vec3 carried_with_tool(const Vec3& p, const kinematics::Transform& from, const kinematics::Transform& to) {
  const Vec3 d = minus(p, from.position);
  const auto& r = from.rotation;
  const double lx = r[0][0] * d.x + r[1][0] * d.y + r[2][0] * d.z;  // R^T d
  const double ly = r[0][1] * d.x + r[1][1] * d.y + r[2][1] * d.z;
  const double lz = r[0][2] * d.x + r[1][2] * d.y + r[2][2] * d.z;
  const auto& q = to.rotation;
  return {to.position.x + q[0][0] * lx + q[0][1] * ly + q[0][2] * lz,
          to.position.y + q[1][0] * lx + q[1][1] * ly + q[1][2] * lz,
          to.position.z + q[2][0] * lx + q[2][1] * ly + q[2][2] * lz};
}

// The slot's move of an AimMove::kSlot probe. The pad's move is already in
// the robot's scene; a block's is made after the replay.
struct SlotMove {
  Vec3 by;
  int support_slot = -1;          // the slot the set-down rests on; -1: the pad
  std::vector<Vec3> reference;    // every block's centre at the carry in the expert's own scene
};

// A slot move took when the slot moved by it to within this, and left every
// other block (neither held nor the support) within kUndisturbedM of its place.
constexpr double kSlotMoveToleranceM = 0.003;
constexpr double kUndisturbedM = 0.002;

// Closed loop from `observation` (the block `held` under suction): the
// policy drives through the chunk executor until its executed command first
// releases the block, for at most spec.closed_loop_s. On a let-go,
// s.planned_press is set, s.press_step is the tick (from 0, as a first
// chunk's step) and s.press the block's centre (world) on the tick before.
// Nothing is set when the block is lost under suction, the policy never lets
// go in time, or a chunk ends in a fault.
void run_set_down(policy::Policy& policy, sim::SimRobot& robot, robot::Observation observation, int held,
                  const AimProbeSpec& spec, AimProbeSample& s) {
  const int max_ticks = static_cast<int>(std::lround(spec.closed_loop_s / kControlPeriodS));
  runtime::ChunkExecutor executor(policy, robot, spec.executor);
  int tick = 0;
  bool ended = false;  // let go, or the block lost
  Vec3 before = robot.block_pose(held).position;
  executor.set_step_callback([&](const robot::Action& applied, const robot::Observation&) {
    if (ended) return;  // the rest of the chunk runs; the let-go is already taken
    const int k = tick++;
    if (applied.suction == SuctionCode::kRelease) {
      s.planned_press = true;
      s.press_step = k;
      s.press = before;
      ended = true;
    } else if (robot.held_block() != held) {
      ended = true;  // lost under suction: no let-go to measure
    } else {
      before = robot.block_pose(held).position;
    }
  });
  while (!ended && tick < max_ticks) {
    const runtime::ChunkReport r = executor.run_chunk(observation);
    if (r.end == runtime::ChunkEnd::kRobotFault || r.end == runtime::ChunkEnd::kPolicyFault) break;
  }
  if (s.planned_press && s.press_step >= max_ticks) s.planned_press = false;  // past the time given
}

// The chunk's planned let-go from the expert's carry, the arm moved by
// `offset` (block held) or the slot by `slot`, at rest; nullopt when the
// moved carry is out of reach, the block was lost before the chunk, or the
// slot's move did not take or pushed another block.
std::optional<AimProbeSample> plan_set_down_from(policy::Policy& policy, sim::SimRobot& robot,
                                                 const SetDownHover& hover, const Vec3& offset,
                                                 const SlotMove* slot, const AimProbeSpec& spec) {
  const std::vector<Vec3> at_carry = replay_to_carry(robot, hover);
  const JointVector q0 = robot.q();
  const auto tool = robot.config().tool;
  JointVector q1 = q0;
  if (offset.x != 0 || offset.y != 0) {
    kinematics::Transform beside = kinematics::forward_kinematics(q0, kinematics::Frame::kTool, tool);
    beside.position.x += offset.x;
    beside.position.y += offset.y;
    kinematics::IkOptions ik;
    ik.tool = tool;
    const auto solved = kinematics::inverse_kinematics(beside, q0, ik);
    if (!solved.success) return std::nullopt;
    q1 = solved.q;
  }
  // The block the slot rests on: the one nearest that slot's centre at the carry.
  int support = -1;
  if (slot && slot->support_slot >= 0) {
    const Vec3 under = tasks::goal_poses(robot.scene())[static_cast<std::size_t>(slot->support_slot)].position;
    double nearest = std::numeric_limits<double>::infinity();
    for (int b = 0; b < static_cast<int>(at_carry.size()); ++b) {
      const double d = std::hypot(at_carry[b].x - under.x, at_carry[b].y - under.y);
      if (b != hover.block && d < nearest) nearest = d, support = b;
    }
    if (slot->by.x != 0 || slot->by.y != 0) {
      Pose moved = robot.block_pose(support);
      moved.position.x += slot->by.x;
      moved.position.y += slot->by.y;
      robot.set_block_pose(support, moved);
    }
  }
  // Moved (or held where it is: the same time at rest), sucking.
  const int move_ticks = std::max(1, static_cast<int>(std::lround(spec.move_s / kControlPeriodS)));
  const int rest_ticks = std::max(1, static_cast<int>(std::lround(spec.settle_s / kControlPeriodS)));
  robot::Action a;
  a.suction = SuctionCode::kSuck;
  for (int k = 1; k <= move_ticks + rest_ticks; ++k) {
    const double u = std::min(1.0, static_cast<double>(k) / move_ticks);
    for (int j = 0; j < kNumArmJoints; ++j) a.q_target[j] = q0[j] + (q1[j] - q0[j]) * u;
    robot.step(a);
  }
  if (robot.held_block() != hover.block) return std::nullopt;
  AimProbeSample s;
  if (slot) {
    const Vec3 pad = robot.pad_pose().position;
    s.face_shift = support >= 0 ? minus(robot.block_pose(support).position, at_carry[static_cast<std::size_t>(support)])
                                : Vec3{pad.x - hover.pad.x, pad.y - hover.pad.y, 0.0};
    if (std::hypot(s.face_shift.x - slot->by.x, s.face_shift.y - slot->by.y) > kSlotMoveToleranceM) return std::nullopt;
    const auto blocks = robot.block_poses();
    for (int b = 0; b < static_cast<int>(blocks.size()); ++b) {
      const Vec3 d = minus(blocks[b].position, slot->reference[static_cast<std::size_t>(b)]);
      if (b != hover.block && b != support && std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z) > kUndisturbedM)
        return std::nullopt;
    }
  }
  const Vec3 slot_centre{hover.slot.x + s.face_shift.x, hover.slot.y + s.face_shift.y, hover.slot.z + s.face_shift.z};
  const robot::Observation observation = robot.observe();
  policy.reset();
  keep_views(observation, spec, s);
  const Vec3 block = robot.block_pose(hover.block).position;
  s.cup = minus(block, slot_centre);
  if (spec.closed_loop_s > 0) {
    run_set_down(policy, robot, observation, hover.block, spec, s);
    if (s.planned_press) s.press = minus(s.press, slot_centre);
    return s;
  }
  const policy::ActionChunk chunk = policy.infer(observation);
  bool sucking = false;
  for (std::size_t k = 0; k < chunk.actions.size(); ++k) {
    const SuctionCode code = chunk.actions[k].suction;
    if (sucking && code == SuctionCode::kRelease) {
      s.planned_press = true;
      s.press_step = static_cast<int>(k);
      const auto now = kinematics::forward_kinematics(observation.q, kinematics::Frame::kTool, tool);
      const auto then = kinematics::forward_kinematics(chunk.actions[k].q_target, kinematics::Frame::kTool, tool);
      s.press = minus(carried_with_tool(block, now, then), slot_centre);
      break;
    }
    sucking = sucking || code == SuctionCode::kSuck;
  }
  return s;
}

std::vector<Vec3> probe_offsets(double o) {
  return {Vec3{0, 0, 0}, Vec3{o, 0, 0}, Vec3{-o, 0, 0}, Vec3{0, o, 0}, Vec3{0, -o, 0}};
}


// Scene `index`'s samples of a set-down probe: the carry as the expert had it
// and moved (the cup, or the slot) by each probe offset.
void probe_set_down(const PolicyProvider& provider, const sim::SceneSpec& scene, const SetDownHover& hover,
                    const AimProbeSpec& spec, int index, AimProbeResult& result) {
  const auto keep = [&](std::optional<AimProbeSample> s, const Vec3& offset) {
    if (!s) {
      ++result.unreachable;
      return;
    }
    s->scene = index;
    s->offset = offset;
    result.samples.push_back(*s);
  };
  if (spec.move == AimMove::kCup) {
    sim::SimRobot robot(scene, spec.sim);
    policy::Policy& policy = provider(robot);
    for (const Vec3& offset : probe_offsets(spec.offset_m))
      keep(plan_set_down_from(policy, robot, hover, offset, nullptr, spec), offset);
    return;
  }
  SlotMove slot;
  slot.support_slot = tasks::goal_slots(scene.task)[static_cast<std::size_t>(hover.slot_index)].support;
  sim::SimConfig physics_only = spec.sim;
  physics_only.image_width = physics_only.image_height = 0;
  physics_only.fovea_zoom = 0;
  {
    sim::SimRobot reference(scene, physics_only);
    slot.reference = replay_to_carry(reference, hover);
  }
  // A slot on a block is moved after each replay, in one robot; a slot on the
  // pad moves with the pad, so its scene is rebuilt with the pad moved (and
  // for kStructure so is a slot on a block's, whose block is moved after the
  // replay, which set it where it was, onto its slot on the moved pad).
  std::unique_ptr<sim::SimRobot> on_blocks;
  for (const Vec3& offset : probe_offsets(spec.offset_m)) {
    slot.by = offset;
    std::unique_ptr<sim::SimRobot> on_pad;
    if (slot.support_slot < 0 || spec.move == AimMove::kStructure) {
      sim::SceneSpec here = scene;
      here.pad.position = {scene.pad.position[0] + offset.x, scene.pad.position[1] + offset.y};
      on_pad = std::make_unique<sim::SimRobot>(here, spec.sim);
    } else if (!on_blocks) {
      on_blocks = std::make_unique<sim::SimRobot>(scene, spec.sim);
    }
    sim::SimRobot& robot = on_pad ? *on_pad : *on_blocks;
    keep(plan_set_down_from(provider(robot), robot, hover, Vec3{0, 0, 0}, &slot, spec), offset);
  }
}

}  // namespace

const char* to_string(AimPhase phase) { return phase == AimPhase::kSetDown ? "set-down" : "press"; }

AimPhase aim_phase_from_string(const std::string& name) {
  if (name == "press") return AimPhase::kPress;
  if (name == "set-down") return AimPhase::kSetDown;
  throw std::invalid_argument("aim probe: phase '" + name + "' is neither press nor set-down");
}

const char* to_string(AimMove move) {
  switch (move) {
    case AimMove::kBlock: return "block";
    case AimMove::kSlot: return "slot";
    case AimMove::kStructure: return "structure";
    case AimMove::kCup: break;
  }
  return "cup";
}

AimMove aim_move_from_string(const std::string& name) {
  if (name == "cup") return AimMove::kCup;
  if (name == "block") return AimMove::kBlock;
  if (name == "slot") return AimMove::kSlot;
  if (name == "structure") return AimMove::kStructure;
  throw std::invalid_argument("aim probe: move '" + name + "' is none of cup, block, slot and structure");
}

std::vector<double> AimProbeResult::press_lateral(bool moved) const {
  std::vector<double> out;
  for (const auto& s : samples) {
    if (s.moved() == moved && s.planned_press) out.push_back(std::hypot(s.press.x, s.press.y));
  }
  return out;
}

std::vector<double> AimProbeResult::follow() const {
  std::vector<double> out;
  const AimProbeSample* unmoved = nullptr;
  for (const auto& s : samples) {
    if (!s.moved()) {
      unmoved = &s;
      continue;
    }
    if (!unmoved || unmoved->scene != s.scene || !unmoved->planned_press || !s.planned_press) continue;
    // Each press in the world: from the face as it lay, plus where that face had moved to.
    const double dx = (s.press.x + s.face_shift.x) - (unmoved->press.x + unmoved->face_shift.x);
    const double dy = (s.press.y + s.face_shift.y) - (unmoved->press.y + unmoved->face_shift.y);
    const double o2 = s.offset.x * s.offset.x + s.offset.y * s.offset.y;
    out.push_back((dx * s.offset.x + dy * s.offset.y) / o2);
  }
  return out;
}

AimProbeResult probe_aim(const PolicyProvider& provider, const AimProbeSpec& spec) {
  if (spec.scenes < 1) throw std::invalid_argument("aim probe: scenes must be >= 1");
  if (spec.lead < 1) throw std::invalid_argument("aim probe: lead must be >= 1 frame");
  if (!(spec.offset_m > 0)) throw std::invalid_argument("aim probe: the offset must be > 0");
  if (spec.set_down < 1) throw std::invalid_argument("aim probe: set_down counts the expert's let-gos from 1");
  if (spec.phase == AimPhase::kSetDown && spec.move == AimMove::kBlock)
    throw std::invalid_argument("aim probe: the set-down is probed by moving the cup or the slot, not the block");
  if (spec.phase == AimPhase::kPress && (spec.move == AimMove::kSlot || spec.move == AimMove::kStructure))
    throw std::invalid_argument("aim probe: the press is probed by moving the cup or the block, not the slot");
  if (!(spec.closed_loop_s >= 0))
    throw std::invalid_argument("aim probe: closed_loop_s must be >= 0 s");
  if (spec.closed_loop_s > 0 && spec.phase != AimPhase::kSetDown)
    throw std::invalid_argument("aim probe: closed_loop_s runs the set-down; the press is probed by its plan");
  AimProbeResult result;
  const auto scenes = tasks::evaluation_scenes(spec.task, spec.colours, spec.scenes, spec.seed);
  for (int i = 0; i < spec.scenes; ++i) {
    const sim::SceneSpec& scene = scenes[static_cast<std::size_t>(i)].spec;
    if (spec.phase == AimPhase::kSetDown) {
      const auto hover = expert_set_down(scene, spec);
      if (!hover) {
        ++result.scenes_without_press;
        continue;
      }
      probe_set_down(provider, scene, *hover, spec, i, result);
      continue;
    }
    const auto hover = expert_hover(scene, spec);
    if (!hover) {
      ++result.scenes_without_press;
      continue;
    }
    sim::SimRobot robot(scene, spec.sim);
    policy::Policy& policy = provider(robot);
    const auto tool = robot.config().tool;
    const kinematics::Transform at = kinematics::forward_kinematics(hover->q, kinematics::Frame::kTool, tool);
    for (const Vec3& offset : probe_offsets(spec.offset_m)) {
      JointVector q = hover->q;
      const bool moved = offset.x != 0 || offset.y != 0;
      Vec3 block_move{0, 0, 0};
      if (moved && spec.move == AimMove::kBlock) {
        // The block as the expert found it (the robot may hold the last sample's move).
        const Vec3 to{hover->face_centre.x + offset.x, hover->face_centre.y + offset.y, hover->face_centre.z};
        if (!clear_of_other_blocks(robot, hover->block, to)) {
          ++result.unreachable;
          continue;
        }
        block_move = offset;
      } else if (moved) {
        kinematics::Transform beside = at;
        beside.position.x += offset.x;
        beside.position.y += offset.y;
        kinematics::IkOptions ik;
        ik.tool = tool;
        const auto solved = kinematics::inverse_kinematics(beside, hover->q, ik);
        if (!solved.success) {
          ++result.unreachable;
          continue;
        }
        q = solved.q;
      }
      AimProbeSample s = plan_from(policy, robot, q, *hover, block_move, spec);
      s.scene = i;
      s.offset = offset;
      result.samples.push_back(s);
    }
  }
  return result;
}

}  // namespace clap::eval
