// `clap kin ...`: Z1 forward and inverse kinematics with the suction tool offset.
//   clap kin fk --q "q1,...,q6" [--frame link06|flange|tool] [--json]
//   clap kin ik --position-mm x,y,z --rpy r,p,y [--frame ...] [--seed-q ...] [--json]
// Angles in radians, positions in millimetres on the command line (metres inside).
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "clap/kinematics/z1_kinematics.h"
#include "command_registry.h"

namespace {

using clap::cli::CommandError;
using namespace clap::kinematics;

std::vector<double> parse_list(const std::string& text, std::size_t count, const char* what) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    while (used < item.size() && std::isspace(static_cast<unsigned char>(item[used]))) ++used;
    if (used == 0 || used != item.size() || !std::isfinite(v))
      throw CommandError(std::string(what) + ": '" + item + "' is not a number");
    out.push_back(v);
  }
  if (out.size() != count)
    throw CommandError(std::string(what) + " needs " + std::to_string(count) + " comma-separated numbers, got " +
                       std::to_string(out.size()));
  return out;
}

struct ToolOptions {
  std::string frame = "tool";
  double flange_offset_mm = ToolGeometry{}.flange_offset_m * 1e3;
  double cup_length_mm = ToolGeometry{}.cup_length_m * 1e3;
  ToolGeometry geometry() const { return {flange_offset_mm * 1e-3, cup_length_mm * 1e-3}; }
  Frame parsed_frame() const {
    try {
      return frame_from_string(frame);
    } catch (const std::invalid_argument& e) {
      throw CommandError(e.what());
    }
  }
};

void add_tool_options(CLI::App* cmd, ToolOptions& t) {
  cmd->add_option("--frame", t.frame, "link06, flange or tool (the cup's lip centre)")->capture_default_str();
  cmd->add_option("--flange-offset-mm", t.flange_offset_mm, "link06 -> flange along link06 x")->capture_default_str();
  cmd->add_option("--cup-length-mm", t.cup_length_mm, "flange -> lip centre")->capture_default_str();
}

nlohmann::json pose_json(const Transform& t, Frame frame) {
  nlohmann::json rot = nlohmann::json::array();
  for (const auto& row : t.rotation) rot.push_back({row[0], row[1], row[2]});
  const auto rpy = rpy_from_rotation(t.rotation);
  return {{"frame", to_string(frame)},
          {"position_mm", {t.position.x * 1e3, t.position.y * 1e3, t.position.z * 1e3}},
          {"rotation", rot},
          {"rpy", {rpy[0] + 0.0, rpy[1] + 0.0, rpy[2] + 0.0}}};  // + 0.0: no "-0.0" in the output
}

void print_pose(const Transform& t, Frame frame) {
  const auto rpy = rpy_from_rotation(t.rotation);
  std::printf("%s: position %.3f %.3f %.3f mm, rpy %.6f %.6f %.6f rad\n", to_string(frame), t.position.x * 1e3,
              t.position.y * 1e3, t.position.z * 1e3, rpy[0], rpy[1], rpy[2]);
}

clap::JointVector to_joints(const std::vector<double>& v) {
  clap::JointVector q{};
  for (int i = 0; i < clap::kNumArmJoints; ++i) q[i] = v[i];
  return q;
}

}  // namespace

CLAP_REGISTER_COMMANDS(kin, [](CLI::App& app) {
  auto* kin = app.add_subcommand("kin", "Z1 forward/inverse kinematics with the suction tool offset");
  kin->require_subcommand(1);

  {
    auto* fk = kin->add_subcommand("fk", "pose of a frame at joint angles q (rad)");
    auto q_text = std::make_shared<std::string>();
    auto tool = std::make_shared<ToolOptions>();
    auto json = std::make_shared<bool>(false);
    fk->add_option("--q", *q_text, "six joint angles, rad, comma separated")->required();
    add_tool_options(fk, *tool);
    fk->add_flag("--json", *json, "print one JSON object");
    fk->callback([=] {
      const auto q = to_joints(parse_list(*q_text, clap::kNumArmJoints, "--q"));
      if (!within_limits(q))
        std::fprintf(stderr, "clap kin fk: warning: q is outside the Z1's joint limits\n");
      const Frame frame = tool->parsed_frame();
      const Transform t = forward_kinematics(q, frame, tool->geometry());
      if (*json) std::printf("%s\n", pose_json(t, frame).dump().c_str());
      else print_pose(t, frame);
    });
  }
  {
    auto* ik = kin->add_subcommand("ik", "joint angles that put a frame at a pose (damped least squares)");
    auto pos_text = std::make_shared<std::string>();
    auto rpy_text = std::make_shared<std::string>("0,1.5707963267948966,0");
    auto seed_text = std::make_shared<std::string>("0,1.2,-1.2,0,0,0");
    auto tool = std::make_shared<ToolOptions>();
    auto json = std::make_shared<bool>(false);
    auto seed = std::make_shared<std::uint64_t>(0);
    ik->add_option("--position-mm", *pos_text, "x,y,z of the frame in the base, mm")->required();
    ik->add_option("--rpy", *rpy_text, "roll,pitch,yaw, rad (R = Rz Ry Rx); default top-down")->capture_default_str();
    ik->add_option("--seed-q", *seed_text, "starting joint angles, rad")->capture_default_str();
    ik->add_option("--seed", *seed, "seed of the random restarts")->capture_default_str();
    add_tool_options(ik, *tool);
    ik->add_flag("--json", *json, "print one JSON object");
    ik->callback([=] {
      const auto p = parse_list(*pos_text, 3, "--position-mm");
      const auto r = parse_list(*rpy_text, 3, "--rpy");
      const auto start = to_joints(parse_list(*seed_text, clap::kNumArmJoints, "--seed-q"));
      Transform target;
      target.position = {p[0] * 1e-3, p[1] * 1e-3, p[2] * 1e-3};
      target.rotation = rotation_from_rpy(r[0], r[1], r[2]);
      IkOptions opt;
      opt.frame = tool->parsed_frame();
      opt.tool = tool->geometry();
      opt.seed = *seed;
      const IkResult res = inverse_kinematics(target, start, opt);
      if (*json) {
        nlohmann::json j{{"success", res.success},
                         {"q", res.q},
                         {"frame", to_string(opt.frame)},
                         {"position_error_mm", res.position_error_m * 1e3},
                         {"rotation_error_rad", res.rotation_error_rad},
                         {"iterations", res.iterations}};
        std::printf("%s\n", j.dump().c_str());
      } else {
        std::printf("q = %.6f,%.6f,%.6f,%.6f,%.6f,%.6f  (residual %.4f mm, %.2e rad)\n", res.q[0], res.q[1],
                    res.q[2], res.q[3], res.q[4], res.q[5], res.position_error_m * 1e3, res.rotation_error_rad);
      }
      if (!res.success) {
        char msg[160];
        std::snprintf(msg, sizeof msg, "no joint solution within the limits reaches that pose (best residual %.2f mm)",
                      res.position_error_m * 1e3);
        throw CommandError(msg);
      }
    });
  }
});
