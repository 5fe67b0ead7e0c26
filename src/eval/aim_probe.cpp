#include "clap/eval/aim_probe.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/sim_robot.h"
#include "clap/tasks/judge.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/trial.h"

namespace clap::eval {

namespace {

Vec3 minus(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }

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

}  // namespace

const char* to_string(AimMove move) { return move == AimMove::kBlock ? "block" : "cup"; }

AimMove aim_move_from_string(const std::string& name) {
  if (name == "cup") return AimMove::kCup;
  if (name == "block") return AimMove::kBlock;
  throw std::invalid_argument("aim probe: move '" + name + "' is neither cup nor block");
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
  AimProbeResult result;
  const auto scenes = tasks::evaluation_scenes(spec.task, spec.colours, spec.scenes, spec.seed);
  for (int i = 0; i < spec.scenes; ++i) {
    const sim::SceneSpec& scene = scenes[static_cast<std::size_t>(i)].spec;
    const auto hover = expert_hover(scene, spec);
    if (!hover) {
      ++result.scenes_without_press;
      continue;
    }
    sim::SimRobot robot(scene, spec.sim);
    policy::Policy& policy = provider(robot);
    const auto tool = robot.config().tool;
    const kinematics::Transform at = kinematics::forward_kinematics(hover->q, kinematics::Frame::kTool, tool);
    const double o = spec.offset_m;
    for (const Vec3& offset : {Vec3{0, 0, 0}, Vec3{o, 0, 0}, Vec3{-o, 0, 0}, Vec3{0, o, 0}, Vec3{0, -o, 0}}) {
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
