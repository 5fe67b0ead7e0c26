// SimRobot: MuJoCo stepping, the cup's seal model and the simulated vacuum line.
//
// The cup model (DESIGN.md §3), evaluated once per physics step from geometry:
//   1. Sample lip_samples points on the lip circle (tool site, radius lip_radius_m, in the
//      plane normal to the cup axis = tool x). For every block take the face whose outward
//      normal points most against the cup axis; a point is "on" that face if it projects
//      inside the 80 mm square and sits within face_gap_m of its plane.
//   2. pressed = the cup geom's contact normal force on that block >= press_force_n.
//   3. Sucking and not latched: no lip point on any face -> open; some -> leaking (the lip
//      throttles the flow); pressed with the whole lip on, tilt < seal_max_tilt_deg and the
//      seeded seal-failure draw passing -> sealed (the block's weld is activated); pressed
//      otherwise -> leaking, latched: a failed press stays a leak, whatever the arm does next,
//      until every lip point is relift_clearance_m clear of every face (the paper's 4.9 s and
//      6.5 s leaks persist until a retry, Sec. III-A).
//   4. Holding: while the held block touches nothing but the cup, the cup carries its whole
//      m (a - g) through the centre of mass (supported blocks load the seal with nothing);
//      its tension T along the cup axis and its peel moment M about the lip centre load
//      the seal as T / F_cap + M / M_cap with F_cap = dP * vacuum * pi r^2 and
//      M_cap = F_cap * r * peel_factor. Beyond 1 for overload_time_s the seal breaks:
//      constraints off, latched leak. The block hangs from a stiff point constraint at the
//      lip and a compliant weld (solref weld_timeconst_s) for its orientation, so an
//      off-centre hold visibly tilts the block in transport.
//   5. The line vacuum follows a first-order response toward the regime's level: 1 sealed,
//      leak_vacuum_min..max by lip coverage leaking, open_vacuum in free air, 0 released (with
//      the faster release_time_constant_s). A held block is let go once the vacuum falls
//      below hold_release_vacuum.
//   6. At pressure_hz the vacuum goes through the module transfer with noise
//      (pressure::module_voltage) and the shared eq. (1) decoder (clap_classify_uv).
#include "clap/sim/sim_robot.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string>

#include "clap/pressure/regime.h"
#include "clap/pressure/sensor_model.h"
#include "clap/sim/fovea.h"

#ifdef CLAP_SIM_WITH_RENDER
#include "clap/render/renderer.h"
#endif

namespace clap::sim {
namespace {

constexpr double kGravity = 9.81;

struct V3 {
  double x = 0, y = 0, z = 0;
};
V3 v3(const mjtNum* p) { return {p[0], p[1], p[2]}; }
V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double norm(V3 a) { return std::sqrt(dot(a, a)); }
// Column c of a row-major 3x3 MuJoCo matrix: the frame's axis c in world coordinates.
V3 column(const mjtNum* m, int c) { return {m[c], m[3 + c], m[6 + c]}; }

int require_id(const mjModel* m, int type, const std::string& name) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0) throw std::runtime_error("sim: the scene has no '" + name + "'");
  return id;
}

Pose pose_from(const mjtNum* pos, const mjtNum* quat) {
  Pose p;
  p.position = {pos[0], pos[1], pos[2]};
  p.quat_wxyz = {quat[0], quat[1], quat[2], quat[3]};
  return p;
}

}  // namespace

const char* to_string(SealState state) {
  switch (state) {
    case SealState::kOpen: return "open";
    case SealState::kLeaking: return "leaking";
    case SealState::kSealed: return "sealed";
  }
  return "open";
}

JointVector home_joints() {
  // inverse_kinematics(top_down_pose(0.25, 0, 0.22, 0)) with the default tool, elbow up;
  // checked by a test (cup axis within 1e-6 of straight down, lip at the stated point).
  static const JointVector home = [] {
    const auto r = kinematics::inverse_kinematics(kinematics::top_down_pose(0.25, 0.0, 0.22, 0.0),
                                                  JointVector{0, 1.3, -1.3, 0, 0, 0});
    return r.q;
  }();
  return home;
}

struct SimRobot::RenderState {
#ifdef CLAP_SIM_WITH_RENDER
  std::unique_ptr<render::Renderer> renderer;
#endif
};

void SimRobot::ModelDeleter::operator()(mjModel_* m) const { mj_deleteModel(m); }
void SimRobot::DataDeleter::operator()(mjData_* d) const { mj_deleteData(d); }
void SimRobot::RenderDeleter::operator()(RenderState* r) const { delete r; }

SimRobot::SimRobot(const SceneSpec& spec, const SimConfig& config) : spec_(spec), config_(config) {
  config_.validate();
  const std::string xml = scene_mjcf(spec_, config_);
  // Compile from memory through a one-file VFS (mjVFS is ~2 MB: keep it off the stack).
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* name = "clap_scene.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), name, static_cast<int>(xml.size())) != 0)
    throw std::runtime_error("sim: cannot allocate the in-memory scene file");
  const int idx = mj_findFileVFS(vfs.get(), name);
  std::memcpy(vfs->filedata[idx], xml.data(), xml.size());
  char error[1024] = "";
  mjModel* m = nullptr;
  {
    // MuJoCo's XML loader keeps the last parsed model in a global (for
    // mj_saveLastXML): scenes built on several threads compile one at a time.
    static std::mutex compile_mutex;
    std::lock_guard lock(compile_mutex);
    m = mj_loadXML(name, vfs.get(), error, sizeof(error));
  }
  mj_deleteVFS(vfs.get());
  if (!m) throw std::runtime_error(std::string("sim: MJCF did not compile: ") + error);
  model_.reset(m);
  model_->opt.enableflags |= mjENBL_MULTICCD;  // several rim contacts (FACTS §7)
  data_.reset(mj_makeData(model_.get()));
  if (!data_) throw std::runtime_error("sim: mj_makeData failed");

  const mjModel* mm = model_.get();
  tool_site_ = require_id(mm, mjOBJ_SITE, kToolSite);
  cup_body_ = require_id(mm, mjOBJ_BODY, kCupBody);
  cup_geom_ = require_id(mm, mjOBJ_GEOM, kCupGeom);
  cup_contype_ = mm->geom_contype[cup_geom_];
  for (int i = 0; i < kNumArmJoints; ++i) {
    const int j = require_id(mm, mjOBJ_JOINT, kinematics::kZ1Joints[i].name);
    joint_qpos_[i] = mm->jnt_qposadr[j];
    joint_dof_[i] = mm->jnt_dofadr[j];
  }
  for (int b = 0; b < block_count(); ++b) {
    const std::string n = "block" + std::to_string(b);
    block_body_.push_back(require_id(mm, mjOBJ_BODY, n));
    block_geom_.push_back(require_id(mm, mjOBJ_GEOM, n));
    const int j = require_id(mm, mjOBJ_JOINT, n + "_free");
    block_qpos_.push_back(mm->jnt_qposadr[j]);
    block_dof_.push_back(mm->jnt_dofadr[j]);
    block_eq_.push_back(require_id(mm, mjOBJ_EQUALITY, "suction" + std::to_string(b)));
    block_lip_eq_.push_back(require_id(mm, mjOBJ_EQUALITY, "suction" + std::to_string(b) + "_lip"));
  }

  for (int k = 0; k < config_.cup.lip_samples; ++k) {
    lip_cos_.push_back(std::cos(2 * M_PI * k / config_.cup.lip_samples));
    lip_sin_.push_back(std::sin(2 * M_PI * k / config_.cup.lip_samples));
  }

  if (config_.image_width > 0) {
#ifdef CLAP_SIM_WITH_RENDER
    render_.reset(new RenderState);
    render::RenderOptions opt;
    opt.width = config_.image_width;
    opt.height = config_.image_height;
    render_->renderer = std::make_unique<render::Renderer>(model_.get(), opt);
#else
    throw std::runtime_error(
        "sim: images requested (image_width > 0) but this build has no renderer (clap_render); "
        "set image_width = image_height = 0");
#endif
  }
  reset(home_joints());
}

SimRobot::~SimRobot() = default;

robot::RobotSchema SimRobot::schema() const {
  robot::RobotSchema s;
  s.name = "sim_z1_suction";
  s.image_width = config_.image_width;
  s.image_height = config_.image_height;
  s.q_min = kinematics::joint_lower_limits();
  s.q_max = kinematics::joint_upper_limits();
  s.control_hz = kControlHz;
  return s;
}

void SimRobot::reset(const JointVector& q) {
  mjModel* m = model_.get();
  mjData* d = data_.get();
  mj_resetData(m, d);
  const JointVector qc = kinematics::clamp_to_limits(q);
  for (int i = 0; i < kNumArmJoints; ++i) {
    d->qpos[joint_qpos_[i]] = qc[i];
    d->ctrl[i] = qc[i];
  }
  for (int b = 0; b < block_count(); ++b) {
    const auto& spec = spec_.blocks[b];
    mjtNum* qp = d->qpos + block_qpos_[b];
    qp[0] = spec.position[0];
    qp[1] = spec.position[1];
    qp[2] = spec.position[2];
    qp[3] = std::cos(spec.yaw / 2);
    qp[4] = 0;
    qp[5] = 0;
    qp[6] = std::sin(spec.yaw / 2);
    m->eq_active[block_eq_[b]] = 0;
    m->eq_active[block_lip_eq_[b]] = 0;
  }
  m->geom_contype[cup_geom_] = cup_contype_;
  last_applied_ = robot::Action{qc, SuctionCode::kRelease};
  seal_ = SealState::kOpen;
  leak_latched_ = false;
  press_draw_ = -1;
  lip_fraction_ = 0;
  press_force_ = 0;
  vacuum_ = 0;
  held_block_ = -1;
  overload_s_ = 0;
  fault_ = false;
  const std::uint64_t root = derive_seed(config_.seed, "sim") ^ spec_.seed;
  seal_rng_ = make_rng(root, "seal-failure");
  noise_rng_ = make_rng(root, "pressure-noise");
  samples_.clear();
  sample_index_ = 0;
  steps_ = 0;
  mj_forward(m, d);
  sample_pressure();  // the board's first sample at t = 0: line at ambient
}

double SimRobot::time_s() const { return data_->time; }

JointVector SimRobot::q() const {
  JointVector q{};
  for (int i = 0; i < kNumArmJoints; ++i) q[i] = data_->qpos[joint_qpos_[i]];
  return q;
}

Pose SimRobot::block_pose(int index) const {
  if (index < 0 || index >= block_count())
    throw std::out_of_range("sim: block index " + std::to_string(index) + " out of range");
  const mjtNum* qp = data_->qpos + block_qpos_[index];
  return pose_from(qp, qp + 3);
}

std::vector<Pose> SimRobot::block_poses() const {
  std::vector<Pose> out;
  for (int b = 0; b < block_count(); ++b) out.push_back(block_pose(b));
  return out;
}

void SimRobot::set_block_pose(int index, const Pose& pose) {
  if (index < 0 || index >= block_count())
    throw std::out_of_range("sim: block index " + std::to_string(index) + " out of range");
  if (held_block_ == index) detach();
  mjtNum* qp = data_->qpos + block_qpos_[index];
  qp[0] = pose.position.x;
  qp[1] = pose.position.y;
  qp[2] = pose.position.z;
  mjtNum q[4] = {pose.quat_wxyz[0], pose.quat_wxyz[1], pose.quat_wxyz[2], pose.quat_wxyz[3]};
  mju_normalize4(q);
  std::copy(q, q + 4, qp + 3);
  std::fill(data_->qvel + block_dof_[index], data_->qvel + block_dof_[index] + 6, 0.0);
  mj_forward(model_.get(), data_.get());
}

Pose SimRobot::pad_pose() const {
  const int g = mj_name2id(model_.get(), mjOBJ_GEOM, "pad");
  mjtNum quat[4];
  mju_mat2Quat(quat, data_->geom_xmat + 9 * g);
  Pose p = pose_from(data_->geom_xpos + 3 * g, quat);
  p.position.z += kPadThicknessM / 2;  // the top face
  return p;
}

Pose SimRobot::tool_pose() const {
  mjtNum quat[4];
  mju_mat2Quat(quat, data_->site_xmat + 9 * tool_site_);
  return pose_from(data_->site_xpos + 3 * tool_site_, quat);
}

std::vector<PressureSample> SimRobot::pressure_samples_since(std::size_t index) const {
  if (index >= samples_.size()) return {};
  return {samples_.begin() + static_cast<std::ptrdiff_t>(index), samples_.end()};
}

robot::ContactReading SimRobot::contact_reading() const {
  robot::ContactReading r;
  if (samples_.empty()) return r;  // kUnknown, never held
  const PressureSample& s = samples_.back();
  r.regime = s.regime;
  r.voltage_v = s.voltage_v;
  r.age_s = std::max(0.0, data_->time - static_cast<double>(s.board_time_us) * 1e-6);
  return r;
}

std::vector<float> SimRobot::ground_truth() const {
  std::vector<float> row;
  const Pose tool = tool_pose();
  const Pose pad = pad_pose();
  row.insert(row.end(), {float(tool.position.x), float(tool.position.y), float(tool.position.z)});
  row.insert(row.end(), {float(pad.position.x), float(pad.position.y), float(kinematics::yaw_of(pad))});
  for (const Pose& b : block_poses())
    row.insert(row.end(), {float(b.position.x), float(b.position.y), float(b.position.z), float(kinematics::yaw_of(b))});
  return row;
}

robot::Observation SimRobot::observe() {
  robot::Observation o;
  o.time_s = data_->time;
  o.q = q();
  o.suction_command = last_applied_.suction;
  o.contact = contact_reading();
  o.instruction = spec_.instruction;
  o.ground_truth = ground_truth();
#ifdef CLAP_SIM_WITH_RENDER
  if (render_) {
    o.third_person = render_->renderer->rgb(data_.get(), kHeadCamera);
    o.wrist = render_->renderer->rgb(data_.get(), kWristCamera);
    // Where the fovea looks comes from the measured joints, as on the real arm.
    if (config_.fovea_zoom > 0)
      o.fovea = render_->renderer->rgb_window(data_.get(), kHeadCamera, fovea_window(o.q, config_.fovea_zoom));
  }
#endif
  return o;
}

robot::StepResult SimRobot::step(const robot::Action& action) {
  robot::StepResult result;
  bool clipped = false;
  result.applied.q_target = kinematics::clamp_to_limits(action.q_target, &clipped);
  result.applied.suction = action.suction == SuctionCode::kSuck ? SuctionCode::kSuck : SuctionCode::kRelease;
  if (clipped || result.applied.suction != action.suction) result.status = robot::StepStatus::kClipped;
  if (fault_) {
    result.status = robot::StepStatus::kFault;
    return result;
  }
  // The servo targets ramp linearly over the period, as the arm's own 500 Hz interpolator
  // would (a 30 Hz staircase would kick the arm at every tick).
  const JointVector from = last_applied_.q_target;
  last_applied_ = result.applied;
  const int n = config_.steps_per_control();
  for (int k = 0; k < n && !fault_; ++k) {
    const double a = static_cast<double>(k + 1) / n;
    for (int i = 0; i < kNumArmJoints; ++i)
      data_->ctrl[i] = from[i] + a * (result.applied.q_target[i] - from[i]);
    physics_step();
  }
  if (!fault_) mj_forward(model_.get(), data_.get());  // exact poses for observe() and the accessors
  if (fault_) result.status = robot::StepStatus::kFault;
  return result;
}

void SimRobot::settle(double seconds) {
  const auto n = static_cast<long>(std::lround(std::max(0.0, seconds) / config_.timestep_s));
  for (int i = 0; i < kNumArmJoints; ++i) data_->ctrl[i] = last_applied_.q_target[i];
  for (long k = 0; k < n && !fault_; ++k) physics_step();
  if (!fault_) mj_forward(model_.get(), data_.get());
}

void SimRobot::physics_step() {
  mjModel* m = model_.get();
  mjData* d = data_.get();
  // Gravity (and Coriolis) compensation as the arm's controller does it; one step stale.
  for (int i = 0; i < kNumArmJoints; ++i) d->qfrc_applied[joint_dof_[i]] = d->qfrc_bias[joint_dof_[i]];
  mj_step(m, d);
  ++steps_;
  for (int i = 0; i < m->nq; ++i)
    if (!std::isfinite(d->qpos[i])) {
      fault_ = true;
      return;
    }
  // After mj_step, positions, contacts and qacc all describe the pre-integration state:
  // the cup model reads them consistently.
  update_cup();
  sample_pressure();
}

void SimRobot::update_cup() {
  const mjModel* m = model_.get();
  mjData* d = data_.get();
  const CupConfig& cup = config_.cup;
  const double dt = m->opt.timestep;
  const bool sucking = last_applied_.suction == SuctionCode::kSuck;
  const double h = kBlockEdgeM / 2;

  const V3 lip = v3(d->site_xpos + 3 * tool_site_);
  const mjtNum* sr = d->site_xmat + 9 * tool_site_;
  const V3 axis = column(sr, 0), u = column(sr, 1), w = column(sr, 2);

  // 1. Lip coverage per block (on the face within face_gap_m; near within relift_clearance_m).
  int best = -1;
  double best_fraction = 0, best_tilt = M_PI;
  bool clear = true;
  // Released: nothing to evaluate (a latched leak is cleared by the release itself).
  const bool need_geometry = (sucking || press_draw_ >= 0) && held_block_ < 0;
  // A block whose centre is farther than this from the lip centre cannot be near the lip.
  const double reach = h * std::sqrt(3.0) + cup.lip_radius_m + cup.relift_clearance_m;
  for (int b = 0; need_geometry && b < block_count(); ++b) {
    const V3 c = v3(d->xpos + 3 * block_body_[b]);
    if (norm(c - lip) > reach) continue;
    const mjtNum* r = d->xmat + 9 * block_body_[b];
    // The face that faces the cup: outward normal most opposed to the cup axis.
    int face_axis = 0;
    double face_sign = 1, best_dot = -2;
    for (int k = 0; k < 3; ++k) {
      const double s = -dot(column(r, k), axis);
      if (std::abs(s) > best_dot) {
        best_dot = std::abs(s);
        face_axis = k;
        face_sign = s >= 0 ? 1 : -1;
      }
    }
    const V3 n = face_sign * column(r, face_axis);
    const V3 e1 = column(r, (face_axis + 1) % 3), e2 = column(r, (face_axis + 2) % 3);
    const V3 face = c + h * n;
    int on = 0, near = 0;
    for (int k = 0; k < cup.lip_samples; ++k) {
      const V3 p = lip + cup.lip_radius_m * (lip_cos_[k] * u + lip_sin_[k] * w);
      const V3 dp = p - face;
      const double height = dot(dp, n);
      const bool inside = std::abs(dot(dp, e1)) <= h && std::abs(dot(dp, e2)) <= h;
      if (!inside || height < -h) continue;
      if (height <= cup.face_gap_m) ++on;
      if (height <= cup.relift_clearance_m) ++near;
    }
    if (near > 0) clear = false;
    const double fraction = static_cast<double>(on) / cup.lip_samples;
    const double tilt = std::acos(std::clamp(dot(n, -1.0 * axis), -1.0, 1.0));
    if (fraction > best_fraction || (fraction == best_fraction && fraction > 0 && tilt < best_tilt)) {
      best = b;
      best_fraction = fraction;
      best_tilt = tilt;
    }
  }
  if (need_geometry) lip_fraction_ = best_fraction;

  // 2. Press: the cup geom's normal force on the candidate block.
  double press = 0;
  if (best >= 0) {
    for (int i = 0; i < d->ncon; ++i) {
      const mjContact& con = d->contact[i];
      const bool pair = (con.geom1 == cup_geom_ && con.geom2 == block_geom_[best]) ||
                        (con.geom2 == cup_geom_ && con.geom1 == block_geom_[best]);
      if (!pair) continue;
      mjtNum f[6];
      mj_contactForce(m, d, i, f);
      press += f[0];
    }
  }

  press_force_ = press;

  // 3./4. The seal state machine.
  double target = 0;
  if (need_geometry && clear) press_draw_ = -1;
  if (!sucking) {
    seal_ = SealState::kOpen;
    leak_latched_ = false;
    target = 0;
  } else if (held_block_ >= 0) {
    seal_ = SealState::kSealed;
    target = 1;
    // The cup's wrench on the block. A block that touches anything but the cup (table, pad,
    // another block) is supported there and loads the seal with nothing that can peel it;
    // free in the air, the cup carries all of it: m (a - g) through the centre of mass.
    const int b = held_block_;
    bool supported = false;
    for (int i = 0; i < d->ncon && !supported; ++i) {
      const mjContact& con = d->contact[i];
      const bool on_block = con.geom1 == block_geom_[b] || con.geom2 == block_geom_[b];
      const bool with_cup = con.geom1 == cup_geom_ || con.geom2 == cup_geom_;
      supported = on_block && !with_cup;
    }
    const double mass = m->body_mass[block_body_[b]];
    const V3 com = v3(d->xipos + 3 * block_body_[b]);
    const V3 acc = v3(d->qacc + block_dof_[b]);  // free joint: linear part, world frame
    const V3 force = supported ? V3{} : mass * (acc - V3{0, 0, -kGravity});
    const V3 moment = cross(com - lip, force);
    const double tension = std::max(0.0, -dot(force, axis));
    const V3 peel = moment - dot(moment, axis) * axis;
    const double f_cap = cup.pump_vacuum_pa * vacuum_ * M_PI * cup.lip_radius_m * cup.lip_radius_m;
    const double m_cap = f_cap * cup.lip_radius_m * cup.peel_factor;
    last_load_ = f_cap > 0 ? tension / f_cap + norm(peel) / m_cap : 1e9;
    overload_s_ = last_load_ > 1.0 ? overload_s_ + dt : 0.0;
    if (overload_s_ >= cup.overload_time_s) {
      detach();
      seal_ = SealState::kLeaking;
      leak_latched_ = true;
      target = cup.leak_vacuum_min;
    }
  } else {
    if (leak_latched_ && clear) leak_latched_ = false;
    if (leak_latched_) {
      seal_ = SealState::kLeaking;
    } else if (best < 0) {
      seal_ = SealState::kOpen;
    } else if (press >= cup.press_force_n) {
      const bool flush = best_fraction >= 1.0 && best_tilt < cup.seal_max_tilt_deg * M_PI / 180;
      // The seeded draw is made for good-looking presses only, once per contact.
      if (flush && press_draw_ < 0)
        press_draw_ =
            std::uniform_real_distribution<double>(0, 1)(seal_rng_) < cup.seal_failure_probability;
      const bool fails = flush && press_draw_ == 1;
      if (flush && !fails) {
        attach(best);
        seal_ = SealState::kSealed;
      } else {
        seal_ = SealState::kLeaking;
        leak_latched_ = true;
      }
    } else {
      seal_ = SealState::kLeaking;  // lip over a face, not pressed: the flow is throttled
    }
    if (seal_ == SealState::kSealed) target = 1;
    else if (seal_ == SealState::kLeaking)
      target = cup.leak_vacuum_min + (cup.leak_vacuum_max - cup.leak_vacuum_min) * best_fraction;
    else target = cup.open_vacuum;
  }

  // 5. First-order line response.
  const double tau = (!sucking && target < vacuum_) ? cup.release_time_constant_s : cup.rise_time_constant_s;
  vacuum_ += (target - vacuum_) * (1 - std::exp(-dt / tau));
  if (held_block_ >= 0 && vacuum_ < cup.hold_release_vacuum) detach();
}

void SimRobot::attach(int block) {
  mjModel* m = model_.get();
  mjData* d = data_.get();
  mj_forward(m, d);  // poses are one step stale after mj_step (FACTS §7)
  const int bb = block_body_[block];
  // Both constraints are written so that they hold exactly at activation: no jump.
  const mjtNum* lip = d->site_xpos + 3 * tool_site_;
  mjtNum in_block[3], in_cup[3], diff[3];
  mju_sub3(diff, lip, d->xpos + 3 * bb);
  mju_mulMatTVec(in_block, d->xmat + 9 * bb, diff, 3, 3);
  mju_sub3(diff, lip, d->xpos + 3 * cup_body_);
  mju_mulMatTVec(in_cup, d->xmat + 9 * cup_body_, diff, 3, 3);
  // connect: [anchor in body1 (cup), anchor in body2 (block)], both the lip centre.
  mjtNum* point = m->eq_data + mjNEQDATA * block_lip_eq_[block];
  mju_copy3(point, in_cup);
  mju_copy3(point + 3, in_block);
  // weld: [anchor (body2 frame), relpos (body1 frame), relquat, torquescale]; relquat is the
  // block's orientation in the cup's frame at this instant.
  mjtNum* weld = m->eq_data + mjNEQDATA * block_eq_[block];
  mju_copy3(weld, in_block);
  mju_copy3(weld + 3, in_cup);
  mjtNum neg[4];
  mju_negQuat(neg, d->xquat + 4 * cup_body_);
  mju_mulQuat(weld + 6, neg, d->xquat + 4 * bb);
  weld[10] = 1.0;  // torquescale
  m->eq_active[block_lip_eq_[block]] = 1;
  m->eq_active[block_eq_[block]] = 1;
  // While sealed, the lip's contact with the face is part of the seal: a rigid rim contact
  // would stop the bellows from letting the block tilt. The cup geom stops colliding until
  // the block is let go.
  m->geom_contype[cup_geom_] = 0;
  held_block_ = block;
  overload_s_ = 0;
}

void SimRobot::detach() {
  if (held_block_ >= 0) {
    model_->geom_contype[cup_geom_] = cup_contype_;
    model_->eq_active[block_eq_[held_block_]] = 0;
    model_->eq_active[block_lip_eq_[held_block_]] = 0;
  }
  held_block_ = -1;
  overload_s_ = 0;
}

void SimRobot::sample_pressure() {
  // Board samples at k / pressure_hz; board time is the sim clock in microseconds.
  const double now = data_->time + 1e-9;
  while (static_cast<double>(sample_index_) / config_.pressure_hz <= now) {
    PressureSample s;
    s.board_time_us = static_cast<std::int64_t>(std::llround(1e6 * static_cast<double>(sample_index_) / config_.pressure_hz));
    s.voltage_v = pressure::module_voltage(config_.circuit, vacuum_, noise_rng_);
    s.regime = static_cast<ContactRegime>(
        clap_classify_uv(pressure::voltage_to_microvolts(s.voltage_v), &config_.circuit.thresholds));  // eq. (1)
    samples_.push_back(s);
    ++sample_index_;
  }
}

}  // namespace clap::sim
