// Recording demonstrations in simulation: see acquisition.h.
#include "clap/collect/acquisition.h"

#include "clap/common/names.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>

#include "clap/common/progress.h"
#include "clap/common/stop_request.h"
#include "clap/data/analysis.h"
#include "clap/data/conversion.h"
#include "clap/data/episode_io.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/runtime/chunk_executor.h"
#include "clap/sim/sim_robot.h"
#include "clap/tasks/judge.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/task_layout.h"

namespace clap::collect {
namespace fs = std::filesystem;
using tasks::ExpertPhase;

const char* to_string(Recording r) {
  switch (r) {
    case Recording::kForwardFull: return "forward";
    case Recording::kReverseFull: return "reverse";
    case Recording::kPickPatch: return "pick";
    case Recording::kPlacePatch: return "place";
    case Recording::kRecoveryPatch: return "recovery";
    case Recording::kCorrectionPatch: return "correction";
    case Recording::kPlaceCorrectionPatch: return "place-correction";
    case Recording::kTakeoverPatch: return "takeover";
    case Recording::kPlaceTakeoverPatch: return "place-takeover";
  }
  return "?";
}

namespace {

constexpr double kDt = 1.0 / kControlHz;
// The expert's time budget a block, sized for the slowest recording
// (forward, with hunting).
constexpr double kExpertSecondsPerBlock = 40.0;

bool is_reverse(Recording r) { return r == Recording::kReverseFull || r == Recording::kPlacePatch; }
bool is_takeover(Recording r) { return r == Recording::kTakeoverPatch || r == Recording::kPlaceTakeoverPatch; }

void append_image(data::ImageSequence& seq, const robot::Image& img) {
  if (img.empty()) return;
  seq.width = img.width;
  seq.height = img.height;
  seq.frames.insert(seq.frames.end(), img.rgb.begin(), img.rgb.end());
}

// A start pose for patches: the cup top-down somewhere above the table, so
// the approach direction varies with the seed; home if IK finds none.
JointVector varied_start(std::uint64_t seed, const kinematics::ToolGeometry& tool) {
  Rng rng = make_rng(seed, "start-pose");
  std::uniform_real_distribution<double> r(0.26, 0.40), az(-0.7, 0.7), z(0.16, 0.26), yaw(-0.5, 0.5);
  const double rr = r(rng), a = az(rng);
  const auto target = kinematics::top_down_pose(rr * std::cos(a), rr * std::sin(a), z(rng), a + yaw(rng));
  kinematics::IkOptions opt;
  opt.tool = tool;
  opt.seed = seed;
  const auto res = kinematics::inverse_kinematics(target, sim::home_joints(), opt);
  return res.success ? res.q : sim::home_joints();
}

// Passes the lead policy's chunks on until one would cross the handover
// within the steps the executor runs of it: command suction (a pick), or,
// with a block held, command its release (a set-down), once at least
// `built_before` slots are filled (tasks::filled_slots). That chunk is cut
// short at a step drawn uniformly from the last `window` before that
// command, and the arm is handed over there.
class CutAtTheHandover final : public policy::Policy {
 public:
  CutAtTheHandover(policy::Policy& lead, const sim::SimRobot& robot, bool at_release, int built_before,
                   const runtime::ExecutorConfig& executor, int window, Rng& rng)
      : lead_(lead),
        robot_(robot),
        at_release_(at_release),
        built_before_(built_before),
        executor_(executor),
        window_(window),
        rng_(rng) {}
  policy::PolicyInfo info() const override { return lead_.info(); }
  void reset() override {
    lead_.reset();
    handed_over_ = false;
  }
  policy::ActionChunk infer(const robot::Observation& observation) override {
    policy::ActionChunk chunk = lead_.infer(observation);
    const int horizon = runtime::executed_horizon(chunk, executor_);
    if (at_release_ && robot_.held_block() < 0) return chunk;
    if (built_before_ > 0 && built() < built_before_) return chunk;
    const SuctionCode handover_command = at_release_ ? SuctionCode::kRelease : SuctionCode::kSuck;
    int k = 0;
    while (k < horizon && chunk.actions[std::size_t(k)].suction != handover_command) ++k;
    if (k < horizon) {
      chunk.actions.resize(std::size_t(std::uniform_int_distribution<int>(std::max(0, k - window_), k)(rng_)));
      handed_over_ = true;
    }
    return chunk;
  }
  bool handed_over() const { return handed_over_; }
  int built() const {
    return static_cast<int>(tasks::filled_slots(robot_.scene(), robot_.block_poses(), robot_.held_block()).size());
  }

 private:
  policy::Policy& lead_;
  const sim::SimRobot& robot_;
  bool at_release_;
  int built_before_;
  runtime::ExecutorConfig executor_;
  int window_;
  Rng& rng_;
  bool handed_over_ = false;
};

// The scripted expert builds the task's first `blocks` blocks from where the
// arm stands and stops once its cup has let go of the last and risen clear
// (the next block's approach, or home). Returns why it could not, or "".
std::string expert_builds(sim::SimRobot& robot, const RecordOptions& o, int blocks) {
  tasks::ExpertConfig ecfg = o.expert;
  ecfg.mode = tasks::ExpertMode::kAssemble;
  ecfg.seed = derive_seed(o.seed, "expert-before");
  tasks::ScriptedExpert expert(robot, ecfg);
  expert.reset();
  const long max_ticks = std::lround(kExpertSecondsPerBlock * blocks / kDt);
  for (long tick = 0; tick < max_ticks; ++tick) {
    const robot::Observation obs = robot.observe();
    const policy::ActionChunk chunk = expert.infer(obs);
    const ExpertPhase phase = expert.phase();
    if (expert.gave_up()) return "the expert gave up a grasp before block " + std::to_string(blocks + 1);
    const bool clear = phase == ExpertPhase::kApproach || phase == ExpertPhase::kHome || phase == ExpertPhase::kDone;
    if (clear && robot.held_block() < 0 &&
        int(tasks::filled_slots(robot.scene(), robot.block_poses(), -1).size()) >= blocks)
      return "";
    if (chunk.actions.empty()) return "the expert returned an empty chunk before block " + std::to_string(blocks + 1);
    if (robot.step(chunk.actions.front()).status == robot::StepStatus::kFault)
      return "the simulation faulted while the expert built the blocks before the takeover";
  }
  return "the expert built too few blocks before block " + std::to_string(blocks + 1) + " in time";
}

// The lead-in of a takeover patch at the task's `block`-th block (1 = the
// first): the lead policy runs through the chunk executor, as in an
// evaluation, until the handover, `block` x `max_s` at most (`max_s` alone
// when the expert built the blocks before it). At the first
// block, past that the arm is handed over wherever the policy has taken it;
// at a later one the take fails unless the structure got that far. Returns
// why the take failed, or "".
std::string lead_until_handover(sim::SimRobot& robot, const RecordOptions& o, int block, Rng& rng) {
  CutAtTheHandover cut(*o.lead_policy, robot, o.kind == Recording::kPlaceTakeoverPatch, block - 1, o.lead_executor,
                       o.handover_window_steps, rng);
  cut.reset();
  runtime::ChunkExecutor executor(cut, robot, o.lead_executor);
  robot::Observation obs = robot.observe();
  const double end_s = obs.time_s + o.lead_max_s * (o.expert_builds_before ? 1 : block);
  while (!cut.handed_over() && obs.time_s < end_s) {
    const runtime::ChunkReport report = executor.run_chunk(obs);
    if (report.end == runtime::ChunkEnd::kPolicyFault) return "the lead policy failed: " + report.error;
    if (report.end == runtime::ChunkEnd::kRobotFault) return "the simulation faulted under the lead policy";
    if (report.steps_executed == 0 && !cut.handed_over()) return "the lead policy returned an empty chunk";
  }
  if (!cut.handed_over() && cut.built() < block - 1 && o.expert_builds_before)
    return "of the expert's " + std::to_string(block - 1) + " blocks before block " + std::to_string(block) + ", " +
           std::to_string(cut.built()) + " stood when the lead's time ran out";
  if (!cut.handed_over() && cut.built() < block - 1)
    return "the lead policy built " + std::to_string(cut.built()) + " of the " + std::to_string(block - 1) +
           " blocks before block " + std::to_string(block) + " in time";
  return "";
}

bool is_built(const std::vector<tasks::FilledSlot>& built, int block) {
  return std::any_of(built.begin(), built.end(), [&](const tasks::FilledSlot& f) { return f.block == block; });
}
bool is_filled(const std::vector<tasks::FilledSlot>& built, int slot) {
  return std::any_of(built.begin(), built.end(), [&](const tasks::FilledSlot& f) { return f.slot == slot; });
}

// The open goal slot nearest `p`, horizontally: not built, and resting on
// the pad or on a built slot.
int nearest_open_slot(const sim::SceneSpec& scene, const std::vector<tasks::FilledSlot>& built, const Vec3& p) {
  const auto slots = tasks::goal_slots(scene.task);
  const auto goals = tasks::goal_poses(scene);
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < slots.size(); ++i) {
    if (is_filled(built, int(i)) || (slots[i].support >= 0 && !is_filled(built, slots[i].support))) continue;
    const double d = std::hypot(goals[i].position.x - p.x, goals[i].position.y - p.y);
    if (d < best_d) best = int(i), best_d = d;
  }
  return best;
}

// The block not built whose top face is nearest the cup tip, horizontally.
int nearest_free_block(const sim::SimRobot& robot, const std::vector<tasks::FilledSlot>& built) {
  const Vec3 tip = robot.tool_pose().position;
  int best = -1;
  double best_d = 0.0;
  const auto poses = robot.block_poses();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (is_built(built, int(i))) continue;
    const double d = std::hypot(poses[i].position.x - tip.x, poses[i].position.y - tip.y);
    if (best < 0 || d < best_d) best = int(i), best_d = d;
  }
  return best;
}

// The placements a placement correction onto a block can be drawn for: those,
// in the order placed (placement i fills slot i), whose slot rests on another.
std::vector<int> placements_onto_a_block(sim::Task task) {
  std::vector<int> out;
  const std::vector<tasks::GoalSlot> slots = tasks::goal_slots(task);
  for (std::size_t i = 0; i < slots.size(); ++i)
    if (slots[i].support >= 0) out.push_back(int(i));
  return out;
}

// Where each placement on the pad before `corrected` is set down off its slot
// (RecordOptions::support_offset_min_m): a drawn distance in a drawn
// direction, turned away from the slot beside (P4), where the next block of
// the layer goes, by flipping its component towards it.
std::vector<Vec3> support_set_down_offsets(const sim::SceneSpec& scene, int corrected, double min_m, double max_m,
                                           Rng& rng) {
  const std::vector<tasks::GoalSlot> slots = tasks::goal_slots(scene.task);
  const std::vector<Pose> goals = tasks::goal_poses(scene);
  std::vector<Vec3> out(std::size_t(std::max(corrected, 0)));
  for (std::size_t i = 0; i < out.size(); ++i) {
    const double r = std::uniform_real_distribution<double>(min_m, max_m)(rng);
    const double a = std::uniform_real_distribution<double>(-M_PI, M_PI)(rng);
    if (slots[i].support >= 0) continue;  // a block set on a block stays on it
    Vec3 d{r * std::cos(a), r * std::sin(a), 0.0};
    if (slots[i].side_neighbour >= 0) {
      const Vec3& here = goals[i].position;
      const Vec3& beside = goals[std::size_t(slots[i].side_neighbour)].position;
      const double ux = here.x - beside.x, uy = here.y - beside.y, n = std::hypot(ux, uy);
      const double along = (d.x * ux + d.y * uy) / n;
      if (along < 0) d = {d.x - 2 * along * ux / n, d.y - 2 * along * uy / n, 0.0};
    }
    out[i] = d;
  }
  return out;
}

}  // namespace

RecordResult record_demonstration(const RecordOptions& o) {
  if (o.image_px < 0) throw std::invalid_argument("record_demonstration: image_px must be >= 0");
  if (!(o.correction_offset_min_m > 0 && o.correction_offset_min_m <= o.correction_offset_max_m))
    throw std::invalid_argument("record_demonstration: the correction offsets need 0 < min <= max");
  if (!(o.correction_dwell_s >= 0 && o.correction_dwell_s <= kMaxCorrectionDwellS))
    throw std::invalid_argument("record_demonstration: the correction dwell must be 0 to " +
                                std::to_string(static_cast<int>(kMaxCorrectionDwellS)) + " s");
  // Like the correction offsets, the support offsets shape one kind only.
  if (!(o.support_offset_min_m >= 0 && o.support_offset_min_m <= o.support_offset_max_m))
    throw std::invalid_argument("record_demonstration: the support offsets need 0 <= min <= max");
  const bool support_off = o.kind == Recording::kPlaceCorrectionPatch && o.support_offset_max_m > 0;
  if (support_off && placements_onto_a_block(o.task).empty())
    throw std::invalid_argument(std::string("record_demonstration: support offsets need a task that stacks (P2, P4); ") +
                                sim::to_string(o.task) + " sets no block on another");
  const bool place_takeover = o.kind == Recording::kPlaceTakeoverPatch;
  const bool takeover = is_takeover(o.kind);
  if (takeover && o.lead_policy == nullptr)
    throw std::invalid_argument("record_demonstration: a takeover patch needs a lead policy");
  if (takeover && !(o.lead_max_s > 0))
    throw std::invalid_argument("record_demonstration: the lead policy's time must be > 0 s");
  if (takeover && o.handover_window_steps < 0)
    throw std::invalid_argument("record_demonstration: the handover window must be >= 0 steps");
  const auto wall0 = std::chrono::steady_clock::now();
  RecordResult result;

  // The scene: randomised; for reverse kinds the finished structure built "by hand".
  const sim::SceneSpec scene = tasks::random_scene(o.task, o.colours, derive_seed(o.seed, "scene")).spec;
  const sim::SceneSpec start_scene = is_reverse(o.kind) ? tasks::built_structure(scene) : scene;
  if (takeover && (o.takeover_block < 0 || o.takeover_block > int(scene.blocks.size())))
    throw std::invalid_argument("record_demonstration: the takeover block must be 1 to the task's " +
                                std::to_string(scene.blocks.size()) + " blocks, or 0 (drawn per take)");

  sim::SimConfig simcfg = o.sim;
  simcfg.image_width = simcfg.image_height = o.image_px;
  simcfg.fovea_zoom = o.image_px > 0 ? o.fovea_zoom : 0.0;
  simcfg.seed = derive_seed(o.seed, "sim");
  sim::SimRobot robot(start_scene, simcfg);
  const bool recovery = o.kind == Recording::kRecoveryPatch;
  const bool correction = o.kind == Recording::kCorrectionPatch;
  const bool place_correction = o.kind == Recording::kPlaceCorrectionPatch;
  const bool pick = o.kind == Recording::kPickPatch || recovery || correction || (takeover && !place_takeover);
  const bool patch = pick || o.kind == Recording::kPlacePatch || place_correction || place_takeover;
  robot.reset(patch ? varied_start(o.seed, simcfg.tool) : sim::home_joints());
  robot.settle(0.2);  // let a spawned structure come to rest before recording

  // A takeover patch: the lead policy drives first, up to the task's n-th
  // block; the expert goes on from the structure as the lead left it. In a
  // mono scene it serves the block the policy went for (or holds), in a poly
  // scene the first block of the stacking order not yet built.
  int served_block = 0, served_slot = -1;
  std::vector<tasks::FilledSlot> built;
  if (takeover) {
    const int blocks = int(scene.blocks.size());
    Rng block_rng = make_rng(o.seed, "takeover-block");
    result.handover_block =
        o.takeover_block > 0 ? o.takeover_block : std::uniform_int_distribution<int>(1, blocks)(block_rng);
    Rng rng = make_rng(o.seed, "takeover");
    if (o.expert_builds_before && result.handover_block > 1)
      result.why = expert_builds(robot, o, result.handover_block - 1);
    if (result.why.empty()) result.why = lead_until_handover(robot, o, result.handover_block, rng);
    const int held = robot.held_block();
    built = tasks::filled_slots(scene, robot.block_poses(), held);
    if (result.why.empty() && !place_takeover && held >= 0) result.why = "a block was held at the handover";
    if (result.why.empty() && place_takeover && held < 0) result.why = "no block was held at the handover";
    if (result.why.empty() && int(built.size()) == blocks) result.why = "the structure was built at the handover";
    if (o.colours == sim::Colours::kMono) {
      served_block = place_takeover ? std::max(held, 0) : std::max(nearest_free_block(robot, built), 0);
    } else {
      while (served_block + 1 < blocks && is_built(built, served_block)) ++served_block;
    }
    if (result.why.empty() && place_takeover && held != served_block)
      result.why = "the lead policy carries block " + std::to_string(held) + "; block " +
                   std::to_string(served_block) + " is stacked next";
    const Pose block = robot.block_pose(served_block);
    if (place_takeover && o.colours == sim::Colours::kMono) served_slot = nearest_open_slot(scene, built, block.position);
    const int slot = served_slot >= 0 ? served_slot : served_block;  // poly: block i fills slot i
    const Vec3 from = place_takeover ? tasks::goal_poses(scene)[std::size_t(std::max(slot, 0))].position
                                     : robot.tool_pose().position;
    result.handover_s = robot.observe().time_s;
    result.handover_offset_m = std::hypot(from.x - block.position.x, from.y - block.position.y);
    if (!result.why.empty()) {
      result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
      return result;
    }
  }

  OperatorConfig op = o.op;
  op.seed = derive_seed(o.seed, "operator");
  op.hunt = o.kind == Recording::kForwardFull;
  if (patch && o.placement == data::ContactPlacement::kOffCentre) {
    op.contact_offset_m = o.off_centre_m > 0 ? o.off_centre_m : off_centre_limit_m(simcfg.cup.lip_radius_m);
    Rng rng = make_rng(o.seed, "contact-edge");
    op.contact_direction_rad = (M_PI / 2.0) * double(std::uniform_int_distribution<int>(0, 3)(rng));
  } else if (patch) {
    op.contact_offset_m = 0.0;
  }
  if (recovery) {
    Rng rng = make_rng(o.seed, "miss");
    op.miss_offset_m = std::uniform_real_distribution<double>(kRecoveryMissMinM, kRecoveryMissMaxM)(rng);
  }
  if (correction) {
    Rng rng = make_rng(o.seed, "hover-offset");
    op.hover_offset_m = std::uniform_real_distribution<double>(o.correction_offset_min_m, o.correction_offset_max_m)(rng);
    op.hover_dwell_s = o.correction_dwell_s;
  }
  if (place_correction) {
    Rng rng = make_rng(o.seed, "place-hover-offset");
    op.place_hover_offset_m =
        std::uniform_real_distribution<double>(o.correction_offset_min_m, o.correction_offset_max_m)(rng);
    if (support_off) {
      const std::vector<int> onto = placements_onto_a_block(o.task);
      op.place_correction_block = onto[std::uniform_int_distribution<std::size_t>(0, onto.size() - 1)(rng)];
      op.set_down_offsets = support_set_down_offsets(scene, op.place_correction_block, o.support_offset_min_m,
                                                     o.support_offset_max_m, rng);
    } else {
      op.place_correction_block = std::uniform_int_distribution<int>(0, int(scene.blocks.size()) - 1)(rng);
    }
  }
  auto human = std::make_shared<HumanLikeOperator>(robot, op);
  tasks::ExpertConfig ecfg = o.expert;
  ecfg.mode = is_reverse(o.kind) ? tasks::ExpertMode::kDisassemble : tasks::ExpertMode::kAssemble;
  ecfg.seed = derive_seed(o.seed, "expert");
  ecfg.first_move_at_cup_height = takeover;
  ecfg.built = built;
  if (takeover && o.colours == sim::Colours::kMono) {
    ecfg.first_block = served_block;
    ecfg.first_slot = served_slot;
  }
  tasks::ScriptedExpert expert(robot, ecfg, human);
  expert.reset();

  data::Episode& e = result.episode;
  e.meta.task = sim::to_string(o.task);
  e.meta.instruction = tasks::instruction(o.task);
  e.meta.direction = is_reverse(o.kind) ? data::Direction::kReverse : data::Direction::kForward;
  e.meta.segment = pick ? data::SegmentKind::kPick
                   : o.kind == Recording::kPlacePatch || place_correction || place_takeover
                       ? data::SegmentKind::kPlace
                       : data::SegmentKind::kFull;
  e.meta.placement = o.placement;
  e.meta.seed = o.seed;
  e.meta.colours = sim::to_string(o.colours);
  e.meta.sim = true;
  e.meta.reversed = false;
  e.meta.software_version = CLAP_VERSION;
  e.meta.fovea_zoom = simcfg.fovea_zoom;

  const double max_s = o.max_seconds > 0 ? o.max_seconds : kExpertSecondsPerBlock * double(scene.blocks.size()) + 20.0;
  const long max_ticks = std::lround(max_s / kDt);
  const std::size_t first_sample = robot.pressure_sample_count();
  int after_lift = -1;
  bool let_go = false;  // a placement takeover's expert has begun its release
  bool finished = false;
  // A recovery patch holds its frames back until the cup lets go of the
  // missed press, then keeps the last kRecoveryLeadFrames of them; a
  // correction patch until the descent (a placement correction: its block's
  // last descent), then keeps kCorrectionLeadFrames.
  struct Frame {
    robot::Observation obs;
    robot::Action applied;
  };
  std::deque<Frame> held_back;
  bool recording = !recovery && !correction && !place_correction;
  const std::size_t lead_frames =
      std::size_t(correction || place_correction ? kCorrectionLeadFrames : kRecoveryLeadFrames);
  auto append_frame = [&e](const Frame& f) {
    e.time_s.push_back(f.obs.time_s);
    e.qpos.push_back(f.obs.q);
    e.suction_command.push_back(std::uint8_t(f.obs.suction_command));
    e.contact_regime.push_back(std::uint8_t(f.obs.contact.regime));
    e.u.push_back(float(u_from_regime(f.obs.contact.regime)));
    e.action_arm.push_back(f.applied.q_target);
    e.action_suction.push_back(std::uint8_t(f.applied.suction));
    append_image(e.images["third_person"], f.obs.third_person);
    append_image(e.images["wrist"], f.obs.wrist);
    if (!f.obs.fovea.empty()) append_image(e.images["fovea"], f.obs.fovea);
    e.privileged_state.push_back(f.obs.ground_truth);
  };
  // One action per inference: the expert's phase is then that of the very next
  // action, which is what the patch boundaries are cut on.
  for (long tick = 0; tick < max_ticks; ++tick) {
    const robot::Observation obs = robot.observe();
    const policy::ActionChunk chunk = expert.infer(obs);
    const ExpertPhase phase = expert.phase();
    if (expert.gave_up()) {
      result.why = "the expert gave up a grasp";
      break;
    }
    if (pick) {
      // Cut a few frames after the sealed block has left the table.
      if (after_lift < 0 && robot.held_block() >= 0 && phase == ExpertPhase::kTransport) after_lift = 0;
      if (after_lift >= 0 && ++after_lift > 10) finished = true;
    } else if (o.kind == Recording::kPlacePatch) {
      // Cut while still holding, before the drop: reversed, it starts in transit.
      if (robot.held_block() >= 0 && (phase == ExpertPhase::kHover || phase == ExpertPhase::kPlaceDescend))
        finished = true;
    } else if (place_correction) {
      // Cut once the cup has let go and risen clear of the block it set down.
      if (recording && phase != ExpertPhase::kPlaceDescend && phase != ExpertPhase::kRelease &&
          phase != ExpertPhase::kRetreat)
        finished = true;
    } else if (place_takeover) {
      let_go = let_go || phase == ExpertPhase::kRelease;
      // Checked before the release from the first step on: the lead may hand
      // over a block already slipping off the cup, before the expert has
      // planned a carry.
      if (!let_go && robot.held_block() != served_block) {
        result.why = "the block was lost before the set-down";
        break;
      }
      // Cut, as a placement correction, once the cup has let go and risen clear.
      if (let_go && phase != ExpertPhase::kRelease && phase != ExpertPhase::kRetreat) finished = true;
    } else if (expert.done()) {
      finished = true;
    }
    if (finished) break;
    if (chunk.actions.empty()) {
      result.why = "the expert returned an empty chunk";
      break;
    }
    const robot::StepResult step = robot.step(chunk.actions.front());
    if (step.status == robot::StepStatus::kFault) {
      result.why = "the simulation faulted";
      break;
    }
    // Frame t: the observation, and the action actually applied after it.
    Frame frame{obs, step.applied};
    if (!recording) {
      if (!place_correction && robot.held_block() >= 0) {
        result.why = correction ? "the block sealed before the descent" : "the missed press sealed";
        break;
      }
      bool starts = false;
      if (place_correction) {
        // The operator plans with the expert, ahead of execution: it names the
        // block it drew the correction for once that block's plan exists.
        const int corrected = human->place_corrected_block();
        starts = phase == ExpertPhase::kPlaceDescend && corrected >= 0 && expert.current_block() == corrected;
      } else if (correction) {
        starts = phase == ExpertPhase::kDescend;
      } else {
        starts = obs.suction_command == SuctionCode::kSuck && step.applied.suction == SuctionCode::kRelease;
      }
      held_back.push_back(std::move(frame));
      if (held_back.size() > lead_frames + 1) held_back.pop_front();
      if (!starts) continue;
      recording = true;
      for (const Frame& f : held_back) append_frame(f);
      continue;
    }
    append_frame(frame);
  }
  if (!finished && result.why.empty()) result.why = "out of time";
  if (o.image_px == 0) e.images.clear();
  if (finished && o.kind == Recording::kForwardFull) {
    // A person keeps a forward demonstration only if the structure is right.
    const std::vector<Pose> withdrawn = robot.block_poses();
    robot.settle(tasks::kSettleSeconds);
    const tasks::Verdict v = tasks::judge_structure(scene, withdrawn, robot.block_poses());
    if (!v.success) {
      finished = false;
      result.why = "the assembled structure failed the judge: " + v.reason;
    }
  }
  if (e.length() < 2 && finished) {
    finished = false;
    result.why = "nothing recorded";
  }
  result.sim_seconds = double(e.length()) * kDt;
  if (finished) {
    for (std::size_t i = first_sample; i < robot.pressure_sample_count(); ++i) {
      const sim::PressureSample& s = robot.pressure_samples()[i];
      if (double(s.board_time_us) * 1e-6 < e.time_s.front() - kDt) continue;
      if (double(s.board_time_us) * 1e-6 > e.time_s.back() + kDt) break;
      e.pressure.t_us.push_back(s.board_time_us);
      e.pressure.voltage_v.push_back(float(s.voltage_v));
      e.pressure.regime.push_back(std::uint8_t(s.regime));
    }
    if (is_reverse(o.kind)) {
      // A block that slipped off the cup under suction (sealed, then not) would
      // reverse into a seal that forms by itself: a person redoes such a take.
      for (std::size_t t = 1; t < e.length(); ++t) {
        if (e.contact_regime[t - 1] == CLAP_REGIME_SEALED && e.contact_regime[t] != CLAP_REGIME_SEALED &&
            e.suction_command[t] == std::uint8_t(SuctionCode::kSuck)) {
          result.ok = false;
          result.why = "the seal was lost under suction at frame " + std::to_string(t);
          result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
          return result;
        }
      }
      if (o.keep_raw) result.raw = e;
      result.episode = data::reverse_episode(e);  // eq. (8), offline
    }
    result.ok = true;
  }
  result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

EpisodeSink directory_sink(const fs::path& out) {
  return [out](const std::string& name, const RecordResult& r) {
    data::write_episode(out / (name + ".hdf5"), r.episode);
    if (!r.raw.qpos.empty()) data::write_episode(out / "raw" / (name + ".hdf5"), r.raw);
  };
}

namespace {

void accumulate(CollectSummary& s, const RecordResult& r) {
  s.sim_seconds += r.sim_seconds;
  s.wall_seconds += r.wall_seconds;
}

// Tries seeds for one episode until one completes; hands it to the sink.
bool record_one(RecordOptions o, std::uint64_t root, const std::string& stream, int max_attempts,
                const std::string& name, const EpisodeSink& sink, CollectSummary& summary) {
  for (int attempt = 0; attempt < std::max(1, max_attempts); ++attempt) {
    if (attempt > 0 && stop_requested()) return false;  // not given up: collect() reports the stop
    o.seed = derive_seed(root, stream + "/" + std::to_string(attempt));
    const RecordResult r = record_demonstration(o);
    accumulate(summary, r);
    if (!r.ok) {
      ++summary.failed_attempts;
      ++summary.failure_reasons[r.why];
      continue;
    }
    sink(name, r);
    ++summary.written;
    if (is_takeover(o.kind))
      summary.handovers.push_back({o.kind, r.handover_s, r.handover_offset_m, r.handover_block});
    summary.frames += r.episode.length();
    return true;
  }
  ++summary.gave_up;
  return false;
}

std::string numbered(const std::string& prefix, int i) {
  char b[32];
  std::snprintf(b, sizeof b, "_%04d", i);
  return prefix + b;
}

}  // namespace

CollectSummary collect(const CollectOptions& options, const EpisodeSink& sink) {
  if (options.episodes < 0) throw std::invalid_argument("collect: episodes must be >= 0");
  CollectSummary summary;
  std::unique_ptr<Progress> progress;
  if (options.progress)
    progress = std::make_unique<Progress>(std::string("collect ") + sim::to_string(options.record.task) + " " +
                                              to_string(options.record.kind), options.episodes);
  for (int i = 0; i < options.episodes; ++i) {
    if (stop_requested()) {
      summary.stopped = true;
      break;
    }
    RecordOptions o = options.record;
    if (o.kind == Recording::kPickPatch || o.kind == Recording::kPlacePatch)
      o.placement = i % 2 == 0 ? data::ContactPlacement::kCentred : data::ContactPlacement::kOffCentre;
    record_one(o, options.record.seed, std::string(to_string(o.kind)) + "/" + std::to_string(i),
               options.max_attempts, numbered(options.name_prefix, i), sink, summary);
    if (progress) {
      char detail[96];
      std::snprintf(detail, sizeof detail, "%.0fx real time, %d failed tries",
                    summary.wall_seconds > 0 ? summary.sim_seconds / summary.wall_seconds : 0.0,
                    summary.failed_attempts);
      progress->update(i + 1, detail);
    }
  }
  if (progress) progress->finish();
  return summary;
}

CollectSummary collect_patches(sim::Task task, sim::Colours colours, const PatchCounts& counts,
                               std::uint64_t seed, const RecordOptions& base, const EpisodeSink& sink,
                               bool progress) {
  CollectSummary total;
  for (const auto& [kind, count, prefix] :
       {std::tuple{Recording::kPickPatch, counts.picks, std::string("pick")},
        std::tuple{Recording::kPlacePatch, counts.placements, std::string("place")},
        std::tuple{Recording::kRecoveryPatch, counts.recoveries, std::string("recovery")},
        std::tuple{Recording::kCorrectionPatch, counts.corrections, std::string("correction")},
        std::tuple{Recording::kPlaceCorrectionPatch, counts.place_corrections, std::string("place_correction")},
        std::tuple{Recording::kTakeoverPatch, counts.takeovers, std::string("takeover")},
        std::tuple{Recording::kPlaceTakeoverPatch, counts.place_takeovers, std::string("place_takeover")}}) {
    if (count == 0) continue;
    CollectOptions c;
    c.record = base;
    c.record.kind = kind;
    c.record.task = task;
    c.record.colours = colours;
    c.record.seed = derive_seed(seed, prefix);
    c.episodes = count;
    c.name_prefix = std::string(sim::to_string(task)) + "_" + prefix;
    c.progress = progress;
    const CollectSummary s = collect(c, sink);
    total.written += s.written;
    total.failed_attempts += s.failed_attempts;
    total.gave_up += s.gave_up;
    total.sim_seconds += s.sim_seconds;
    total.wall_seconds += s.wall_seconds;
    total.frames += s.frames;
    total.handovers.insert(total.handovers.end(), s.handovers.begin(), s.handovers.end());
    for (const auto& [why, n] : s.failure_reasons) total.failure_reasons[why] += n;
    if (s.stopped) {
      total.stopped = true;
      break;
    }
  }
  return total;
}

std::string describe(const std::string& what, const CollectSummary& s) {
  std::string out;
  char line[512];
  const auto add = [&](int n) { out.append(line, static_cast<std::size_t>(std::min<int>(n, sizeof line - 1))); };
  const double minutes = s.wall_seconds / 60.0;
  add(std::snprintf(line, sizeof line,
                    "%-22s %4d episodes (%d failed tries, %d given up), %.1f min recorded, %zu frames; "
                    "%.1f episodes/min, %.1fx real time\n",
                    what.c_str(), s.written, s.failed_attempts, s.gave_up, s.sim_seconds / 60.0, s.frames,
                    minutes > 0 ? s.written / minutes : 0.0,
                    s.wall_seconds > 0 ? s.sim_seconds / s.wall_seconds : 0.0));
  for (const auto& [why, n] : s.failure_reasons)
    add(std::snprintf(line, sizeof line, "%-22s %4d x %s\n", "failed tries", n, why.c_str()));
  for (const Recording kind : {Recording::kTakeoverPatch, Recording::kPlaceTakeoverPatch}) {
    std::vector<double> times, offsets;
    std::map<int, int> at_block;
    for (const CollectSummary::Handover& h : s.handovers)
      if (h.kind == kind) {
        times.push_back(h.time_s);
        offsets.push_back(1e3 * h.offset_m);
        ++at_block[h.block];
      }
    if (times.empty()) continue;
    const data::Quartiles time = data::quartiles(times), off = data::quartiles(offsets);
    add(std::snprintf(line, sizeof line,
                      "%-22s handed over after %.1f s (quartiles %.1f-%.1f s), %s %.1f mm (quartiles %.1f-%.1f mm); "
                      "medians\n",
                      to_string(kind), time.median, time.q25, time.q75,
                      kind == Recording::kTakeoverPatch ? "the cup from its block's centre"
                                                        : "the held block from its slot",
                      off.median, off.q25, off.q75));
    if (at_block.size() > 1 || at_block.begin()->first > 1) {
      std::string counts;
      for (const auto& [block, n] : at_block)
        counts += (counts.empty() ? "" : ", ") + std::to_string(n) + " at block " + std::to_string(block);
      add(std::snprintf(line, sizeof line, "%-22s handed over %s\n", to_string(kind), counts.c_str()));
    }
  }
  return out;
}

CorpusPreset corpus_preset(const std::string& name) {
  CorpusPreset p;
  p.name = name;
  if (name == "smoke") {
    // Seconds: one task, one of each kind, tiny images.
    p.tasks = {sim::Task::kP1};
    p.reverse_per_task = 1;
    p.forward_p2 = 0;
    p.picks_per_task = 1;
    p.placements_per_task = 1;
    p.recoveries_per_task = 1;
    p.image_px = 32;
  } else if (name == "quick") {
    // Minutes: every task, a few of each, and a small forward/reverse P2 comparison.
    p.reverse_per_task = 4;
    p.forward_p2 = 4;
    p.picks_per_task = 2;
    p.placements_per_task = 4;
    p.recoveries_per_task = 4;
    p.image_px = 64;
  } else if (name == "paper") {
    // Sec. III-D / IV-A: 375 full reversed trajectories over the three tasks,
    // 64 segments per task (16 picks, 48 placements), and 100 forward P2 for tau_dwell.
    // Beyond the paper: 96 recovery patches per task, because a learned policy
    // whose press misses the face otherwise never sees what to do next (the
    // demonstrations' presses all land) and repeats the press (docs/results.md).
    p.reverse_per_task = 125;
    p.forward_p2 = 100;
    p.picks_per_task = 16;
    p.placements_per_task = 48;
    p.recoveries_per_task = 96;
    p.image_px = 96;
  } else {
    throw std::invalid_argument("unknown preset '" + name + "' (smoke, quick, paper); did you mean '" +
                                closest_name(name, {"smoke", "quick", "paper"}) + "'?");
  }
  return p;
}

}  // namespace clap::collect
