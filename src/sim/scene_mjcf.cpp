// MJCF generation. The arm is built from kinematics::kZ1Joints so that the model and the
// analytic FK share one table; geometry is primitive (capsules, cylinders, boxes).
//
// Collision bits: arm and cup geoms are contype 2 / conaffinity 0, so they never collide
// with each other (FACTS §7: overlapping link geoms made distant stacks jitter); table, pad
// and blocks are contype 1 / conaffinity 3, so they collide with each other and with the
// arm: the cup cannot be driven through the table, and a block may be knocked (failure
// class E, Sec. IV-D).
#include "clap/sim/scene_mjcf.h"

#include "clap/sim/camera_geometry.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace clap::sim {
namespace {

using kinematics::kZ1Joints;

struct V3 {
  double x, y, z;
};

V3 sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
V3 normalised(V3 a) {
  const double n = std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z);
  return {a.x / n, a.y / n, a.z / n};
}

std::ostream& operator<<(std::ostream& os, V3 v) { return os << v.x << ' ' << v.y << ' ' << v.z; }

// Capsule radii per link (m); link06 and the cup are cylinders (flat ends at the flange).
constexpr double kLinkRadius[kinematics::kZ1Joints.size()] = {0.045, 0.040, 0.035, 0.030, 0.030, 0.030};

// A camera at `pos` looking at `target`, image up as close to world +z as possible.
std::string look_at_xyaxes(V3 pos, V3 target) {
  const V3 f = normalised(sub(target, pos));
  const V3 right = normalised(cross(f, {0, 0, 1}));
  const V3 up = cross(right, f);
  std::ostringstream os;
  os.precision(9);
  os << right << ' ' << up;
  return os.str();
}

// The arm: nested bodies link01..link06, then the flange with the cup.
void write_arm(std::ostream& os, const SimConfig& config) {
  const auto& servo = config.servo;
  os << "    <body name=\"base\" pos=\"0 0 0\">\n"
     << "      <inertial pos=\"0 0 0.03\" mass=\"" << kinematics::kZ1BaseMassKg
     << "\" diaginertia=\"0.0005 0.0005 0.0005\"/>\n"
     << "      <geom name=\"base\" class=\"arm\" type=\"cylinder\" size=\"0.05 0.029\" pos=\"0 0 0.029\"/>\n";
  std::string indent = "      ";
  for (std::size_t i = 0; i < kZ1Joints.size(); ++i) {
    const auto& j = kZ1Joints[i];
    os << indent << "<body name=\"" << j.child_link << "\" pos=\"" << j.origin[0] << ' ' << j.origin[1] << ' '
       << j.origin[2] << "\">\n";
    const std::string in = indent + "  ";
    os << in << "<joint name=\"" << j.name << "\" type=\"hinge\" axis=\"" << j.axis[0] << ' ' << j.axis[1] << ' '
       << j.axis[2] << "\" range=\"" << j.lower << ' ' << j.upper << "\" damping=\"" << servo.damping[i]
       << "\" armature=\"" << servo.armature << "\"/>\n";
    // Link geometry runs from this joint to the next joint (or the flange for link06).
    const V3 to = i + 1 < kZ1Joints.size()
                      ? V3{kZ1Joints[i + 1].origin[0], kZ1Joints[i + 1].origin[1], kZ1Joints[i + 1].origin[2]}
                      : V3{config.tool.flange_offset_m, 0, 0};
    const double len = std::sqrt(to.x * to.x + to.y * to.y + to.z * to.z);
    const double r = kLinkRadius[i];
    const double m = j.child_mass;
    // A rod's inertia about its centre, floored so that short links stay well conditioned.
    const double ia = std::max(m * r * r / 2, 1e-5);
    const double ib = std::max(m * (3 * r * r + len * len) / 12, 1e-5);
    const double ii = std::max(ia, ib);
    os << in << "<inertial pos=\"" << to.x / 2 << ' ' << to.y / 2 << ' ' << to.z / 2 << "\" mass=\"" << m
       << "\" diaginertia=\"" << ii << ' ' << ii << ' ' << ii << "\"/>\n";
    const char* type = i + 1 < kZ1Joints.size() ? "capsule" : "cylinder";
    if (len > 1e-6)
      os << in << "<geom name=\"" << j.child_link << "\" class=\"arm\" type=\"" << type << "\" size=\"" << r
         << "\" fromto=\"0 0 0 " << to << "\"/>\n";
    indent = in;
  }
  // Inside link06: its site, then the flange body carrying the cup and the wrist camera.
  const double lip = config.tool.cup_length_m;
  const double rad = config.cup.lip_radius_m;
  const CameraMount& wrist = kWristCameraMount;  // camera_geometry.h
  os << indent << "<site name=\"link06_site\" pos=\"0 0 0\" size=\"0.005\" rgba=\"0 0 1 0\"/>\n"
     << indent << "<body name=\"" << kCupBody << "\" pos=\"" << config.tool.flange_offset_m << " 0 0\">\n"
     << indent << "  <inertial pos=\"" << lip / 2 << " 0 0\" mass=\"0.08\" diaginertia=\"3e-5 3e-5 3e-5\"/>\n"
     << indent << "  <geom name=\"flange_plate\" class=\"arm\" type=\"cylinder\" size=\"0.032 0.004\" "
     << "pos=\"0.004 0 0\" zaxis=\"1 0 0\" rgba=\"0.25 0.25 0.28 1\"/>\n"
     << indent << "  <geom name=\"" << kCupGeom << "\" class=\"arm\" type=\"cylinder\" size=\"" << rad << ' ' << lip / 2
     << "\" pos=\"" << lip / 2 << " 0 0\" zaxis=\"1 0 0\" rgba=\"0.1 0.1 0.1 1\" friction=\"1.2 0.02 0.001\"/>\n"
     << indent << "  <site name=\"" << kToolSite << "\" pos=\"" << lip << " 0 0\" size=\"0.004\" rgba=\"1 0 0 0\"/>\n"
     // D435 on the flange, beside the cup, looking along the cup axis; image up = flange +z.
     << indent << "  <camera name=\"" << kWristCamera << "\" pos=\"" << wrist.position[0] << ' '
     << wrist.position[1] << ' ' << wrist.position[2] << "\" xyaxes=\"" << wrist.right[0] << ' ' << wrist.right[1]
     << ' ' << wrist.right[2] << ' ' << wrist.up[0] << ' ' << wrist.up[1] << ' ' << wrist.up[2] << "\" fovy=\""
     << wrist.fovy_deg << "\"/>\n"
     << indent << "  <geom name=\"wrist_camera\" class=\"arm\" type=\"box\" size=\"0.0125 0.045 0.0125\" "
     << "pos=\"0.0 0 0.055\" rgba=\"0.2 0.2 0.2 1\"/>\n"
     << indent << "</body>\n";
  for (std::size_t i = kZ1Joints.size(); i > 0; --i) {
    indent.resize(indent.size() - 2);
    os << indent << "</body>\n";
  }
  os << "    </body>\n";
}

}  // namespace

void validate_scene(const SceneSpec& spec) {
  const int expected = block_count(spec.task);
  if (static_cast<int>(spec.blocks.size()) != expected)
    throw std::invalid_argument(std::string("scene: task ") + to_string(spec.task) + " needs " +
                                std::to_string(expected) + " blocks, the spec has " +
                                std::to_string(spec.blocks.size()));
  auto finite = [](double v) { return std::isfinite(v); };
  if (!finite(spec.pad.position[0]) || !finite(spec.pad.position[1]) || !finite(spec.pad.yaw) ||
      !(spec.pad.size[0] > 0) || !(spec.pad.size[1] > 0))
    throw std::invalid_argument("scene: pad pose or size is not finite and positive");
  for (const auto& b : spec.blocks) {
    if (b.name.empty()) throw std::invalid_argument("scene: a block has no name");
    if (!finite(b.position[0]) || !finite(b.position[1]) || !finite(b.position[2]) || !finite(b.yaw))
      throw std::invalid_argument("scene: block '" + b.name + "' has a non-finite pose");
    if (b.position[2] < kBlockEdgeM / 2 - 1e-3)
      throw std::invalid_argument("scene: block '" + b.name + "' is below the table (centre z < 40 mm)");
  }
}

std::string scene_mjcf(const SceneSpec& spec, const SimConfig& config) {
  config.validate();
  validate_scene(spec);
  std::ostringstream os;
  os.precision(12);
  const int offw = std::max(640, config.image_width), offh = std::max(480, config.image_height);
  os << "<mujoco model=\"clap_" << to_string(spec.task) << "\">\n"
     << "  <compiler angle=\"radian\" autolimits=\"true\"/>\n"
     // Elliptic cones with impratio 10 were drift-free for stacks (FACTS §7); multi-point
     // convex collision gives several contacts around the cup rim (flush vs tilted).
     << "  <option timestep=\"" << config.timestep_s << "\" cone=\"elliptic\" impratio=\"10\" "
     << "integrator=\"Euler\">\n"
     << "    <flag multiccd=\"enable\"/>\n"
     << "  </option>\n"
     << "  <size nconmax=\"400\" njmax=\"1600\"/>\n"
     << "  <visual>\n"
     << "    <global offwidth=\"" << offw << "\" offheight=\"" << offh << "\"/>\n"
     << "    <quality shadowsize=\"2048\"/>\n"
     << "    <headlight ambient=\"0.35 0.35 0.35\" diffuse=\"0.4 0.4 0.4\" specular=\"0.1 0.1 0.1\"/>\n"
     << "  </visual>\n"
     << "  <default>\n"
     << "    <default class=\"arm\">\n"
     << "      <geom contype=\"2\" conaffinity=\"0\" rgba=\"0.75 0.75 0.78 1\" friction=\"0.6 0.005 0.0001\"/>\n"
     << "    </default>\n"
     << "    <default class=\"block\">\n"
     << "      <geom type=\"box\" contype=\"1\" conaffinity=\"3\" friction=\"" << config.block_friction
     << " 0.005 0.0001\"/>\n"
     << "    </default>\n"
     << "  </default>\n"
     << "  <asset>\n"
     << "    <texture name=\"grid\" type=\"2d\" builtin=\"checker\" rgb1=\"0.62 0.56 0.48\" rgb2=\"0.58 0.52 0.45\" "
     << "width=\"256\" height=\"256\"/>\n"
     << "    <material name=\"table\" texture=\"grid\" texrepeat=\"8 8\" reflectance=\"0\"/>\n"
     << "  </asset>\n"
     << "  <worldbody>\n"
     << "    <light name=\"top\" directional=\"true\" pos=\"0 0 2\" dir=\"0 0 -1\" diffuse=\"0.6 0.6 0.6\" "
     << "castshadow=\"false\"/>\n"
     << "    <light name=\"side\" directional=\"true\" pos=\"-1 -1 1.5\" dir=\"1 1 -1.2\" diffuse=\"0.3 0.3 0.3\" "
     << "castshadow=\"false\"/>\n"
     << "    <geom name=\"table\" type=\"plane\" size=\"1.2 1.2 0.05\" material=\"table\" contype=\"1\" "
     << "conaffinity=\"3\" friction=\"0.8 0.005 0.0001\"/>\n";
  // Third-person D435 (camera_geometry.h): the whole reachable tabletop (lip radius
  // 0.15..0.5 m in front of the base) is in view (tested), and the arm, standing at the
  // far left of the image, hides less of it than from behind.
  const auto& cam = kHeadCameraPose;
  const V3 head_pos{cam.position[0], cam.position[1], cam.position[2]};
  const V3 head_target{cam.target[0], cam.target[1], cam.target[2]};
  os << "    <camera name=\"" << kHeadCamera << "\" pos=\"" << head_pos << "\" xyaxes=\""
     << look_at_xyaxes(head_pos, head_target) << "\" fovy=\"" << cam.fovy_deg << "\"/>\n";
  const auto& pad = spec.pad;
  os << "    <geom name=\"pad\" type=\"box\" size=\"" << pad.size[0] / 2 << ' ' << pad.size[1] / 2 << ' '
     << kPadThicknessM / 2 << "\" pos=\"" << pad.position[0] << ' ' << pad.position[1] << ' ' << kPadThicknessM / 2
     << "\" euler=\"0 0 " << pad.yaw << "\" rgba=\"" << pad.rgb[0] << ' ' << pad.rgb[1] << ' ' << pad.rgb[2]
     << " 1\" contype=\"1\" conaffinity=\"3\" friction=\"0.9 0.005 0.0001\"/>\n";
  write_arm(os, config);
  for (std::size_t i = 0; i < spec.blocks.size(); ++i) {
    const auto& b = spec.blocks[i];
    os << "    <body name=\"block" << i << "\" pos=\"" << b.position[0] << ' ' << b.position[1] << ' '
       << b.position[2] << "\" euler=\"0 0 " << b.yaw << "\">\n"
       << "      <freejoint name=\"block" << i << "_free\"/>\n"
       << "      <geom name=\"block" << i << "\" class=\"block\" size=\"" << kBlockEdgeM / 2 << ' ' << kBlockEdgeM / 2
       << ' ' << kBlockEdgeM / 2 << "\" mass=\"" << config.block_mass_kg << "\" rgba=\"" << b.rgb[0] << ' '
       << b.rgb[1] << ' ' << b.rgb[2] << " 1\"/>\n"
       << "    </body>\n";
  }
  os << "  </worldbody>\n";
  // Position servos at the real limits and efforts.
  os << "  <actuator>\n";
  for (std::size_t i = 0; i < kZ1Joints.size(); ++i) {
    const auto& j = kZ1Joints[i];
    os << "    <position name=\"act" << i + 1 << "\" joint=\"" << j.name << "\" kp=\"" << config.servo.kp[i]
       << "\" ctrlrange=\"" << j.lower << ' ' << j.upper << "\" forcerange=\"" << -j.effort << ' ' << j.effort
       << "\"/>\n";
  }
  os << "  </actuator>\n";
  // Per block, inactive until a seal: a stiff point constraint at the lip (the block does
  // not slide or drop off the cup) and a compliant weld that sets the orientation (the
  // bellows lets an off-centre load tilt the block). SimRobot writes both at seal time.
  os << "  <equality>\n";
  for (std::size_t i = 0; i < spec.blocks.size(); ++i)
    os << "    <connect name=\"suction" << i << "_lip\" body1=\"" << kCupBody << "\" body2=\"block" << i
       << "\" anchor=\"" << config.tool.cup_length_m << " 0 0\" active=\"false\"/>\n"
       << "    <weld name=\"suction" << i << "\" body1=\"" << kCupBody << "\" body2=\"block" << i
       << "\" active=\"false\" solref=\"" << config.cup.weld_timeconst_s << ' ' << config.cup.weld_dampratio
       << "\" solimp=\"" << config.cup.weld_impedance << ' ' << config.cup.weld_impedance << " 0.001\"/>\n";
  os << "  </equality>\n";
  os << "</mujoco>\n";
  return os.str();
}

}  // namespace clap::sim
