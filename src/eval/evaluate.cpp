#include "clap/eval/evaluate.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <memory>
#include <stdexcept>

#include "clap/common/progress.h"
#include "clap/common/rng.h"
#include "clap/policy/config.h"
#include "clap/policy/native_policy.h"
#include "clap/render/renderer.h"
#include "clap/sim/scene_mjcf.h"
#include "clap/sim/sim_robot.h"
#include "clap/tasks/expert.h"
#include "clap/tasks/scene_random.h"
#include "clap/viz/canvas.h"
#include "clap/viz/image_io.h"
#include "clap/viz/overlay.h"
#include "clap/viz/plot.h"

namespace clap::eval {

namespace fs = std::filesystem;

runtime::ExecutorConfig executor_for_variant(const std::string& variant) {
  runtime::ExecutorConfig cfg;
  cfg.abort_enabled = policy::variant_by_name(variant).abort_on_release;
  return cfg;
}

namespace {
nlohmann::json optional_json(const std::optional<double>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}
std::optional<double> optional_from(const nlohmann::json& j, const char* key) {
  if (!j.contains(key) || j.at(key).is_null()) return std::nullopt;
  return j.at(key).get<double>();
}
std::optional<double> median(std::vector<double> v) {
  if (v.empty()) return std::nullopt;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
}  // namespace

nlohmann::json to_json(const TrialResult& t) {
  nlohmann::json j = {{"method", t.method},         {"regime", t.regime},   {"task", t.task},
          {"colours", t.colours},       {"scene_seed", t.scene_seed},
          {"success", t.success},       {"error_mm", t.error_mm},
          {"failure_class", std::string(1, t.failure_class)},
          {"aborts", t.aborts},         {"chunks", t.chunks},   {"steps", t.steps},
          {"sim_seconds", t.sim_seconds}, {"presses", t.presses}};
  j["first_press_lateral_mm"] = optional_json(t.first_press_lateral_mm);
  j["first_press_height_mm"] = optional_json(t.first_press_height_mm);
  j["first_press_tilt_deg"] = optional_json(t.first_press_tilt_deg);
  j["best_press_lateral_mm"] = optional_json(t.best_press_lateral_mm);
  j["first_press_lateral_speed_mm_s"] = optional_json(t.first_press_lateral_speed_mm_s);
  j["first_press_lateral_before_mm"] = optional_json(t.first_press_lateral_before_mm);
  j["first_press_lateral_commanded_mm"] = optional_json(t.first_press_lateral_commanded_mm);
  j["central_presses"] = t.central_presses;
  j["central_presses_sealed"] = t.central_presses_sealed;
  j["central_presses_lifted_clear"] = t.central_presses_lifted;
  j["central_presses_lifted_clear_sealed"] = t.central_presses_lifted_sealed;
  j["central_presses_pressed"] = t.central_presses_pressed;
  j["central_press_lowest_mm"] = t.central_press_lowest_mm;
  j["central_press_lowest_commanded_mm"] = t.central_press_lowest_commanded_mm;
  j["set_down_lateral_mm"] = t.set_down_lateral_mm;
  j["set_down_radial_mm"] = t.set_down_radial_mm;
  j["set_down_tangential_mm"] = t.set_down_tangential_mm;
  j["set_down_along_pad_mm"] = t.set_down_along_pad_mm;
  j["set_down_across_pad_mm"] = t.set_down_across_pad_mm;
  j["set_down_slot"] = t.set_down_slot;
  j["set_down_height_mm"] = t.set_down_height_mm;
  j["set_down_yaw_deg"] = t.set_down_yaw_deg;
  j["set_down_grasp_yaw_deg"] = t.set_down_grasp_yaw_deg;
  j["set_down_carry_turn_deg"] = t.set_down_carry_turn_deg;
  j["set_down_carry_azimuth_deg"] = t.set_down_carry_azimuth_deg;
  j["set_down_taken_again_s"] = t.set_down_taken_again_s;
  j["set_down_withdrawal_mm"] = t.set_down_withdrawal_mm;
  j["set_down_suck_again_s"] = t.set_down_suck_again_s;
  j["drops"] = t.drops;
  j["slots"] = t.slots;
  j["slots_filled"] = t.slots_filled;
  j["slots_filled_most"] = t.slots_filled_most;
  j["slots_lost"] = t.slots_lost;
  j["slots_lost_s"] = t.slots_lost_s;
  j["slots_lost_slot"] = t.slots_lost_slot;
  j["slots_lost_nearest_mm"] = t.slots_lost_nearest_mm;
  j["slots_lost_above_mm"] = t.slots_lost_above_mm;
  j["slots_lost_aside_mm"] = t.slots_lost_aside_mm;
  j["slots_lost_vz_mm_s"] = t.slots_lost_vz_mm_s;
  j["slots_lost_vxy_mm_s"] = t.slots_lost_vxy_mm_s;
  return j;
}

TrialResult trial_from_json(const nlohmann::json& j) {
  TrialResult t;
  t.method = j.at("method");
  t.regime = j.at("regime");
  t.task = j.at("task");
  t.colours = j.at("colours");
  t.scene_seed = j.at("scene_seed");
  t.success = j.at("success");
  t.error_mm = j.at("error_mm");
  const std::string cls = j.at("failure_class");
  t.failure_class = cls.empty() ? '-' : cls[0];
  t.aborts = j.value("aborts", 0);
  t.chunks = j.value("chunks", 0);
  t.steps = j.value("steps", 0);
  t.sim_seconds = j.value("sim_seconds", 0.0);
  t.presses = j.value("presses", 0);
  t.first_press_lateral_mm = optional_from(j, "first_press_lateral_mm");
  t.first_press_height_mm = optional_from(j, "first_press_height_mm");
  t.first_press_tilt_deg = optional_from(j, "first_press_tilt_deg");
  t.best_press_lateral_mm = optional_from(j, "best_press_lateral_mm");
  t.first_press_lateral_speed_mm_s = optional_from(j, "first_press_lateral_speed_mm_s");
  t.first_press_lateral_before_mm = optional_from(j, "first_press_lateral_before_mm");
  t.first_press_lateral_commanded_mm = optional_from(j, "first_press_lateral_commanded_mm");
  t.central_presses = j.value("central_presses", 0);
  t.central_presses_sealed = j.value("central_presses_sealed", 0);
  t.central_presses_lifted = j.value("central_presses_lifted_clear", 0);
  t.central_presses_lifted_sealed = j.value("central_presses_lifted_clear_sealed", 0);
  t.central_presses_pressed = j.value("central_presses_pressed", 0);
  t.central_press_lowest_mm = j.value("central_press_lowest_mm", std::vector<double>{});
  t.central_press_lowest_commanded_mm =
      j.value("central_press_lowest_commanded_mm", std::vector<double>{});
  t.set_down_lateral_mm = j.value("set_down_lateral_mm", std::vector<double>{});
  t.set_down_radial_mm = j.value("set_down_radial_mm", std::vector<double>{});
  t.set_down_tangential_mm = j.value("set_down_tangential_mm", std::vector<double>{});
  t.set_down_along_pad_mm = j.value("set_down_along_pad_mm", std::vector<double>{});
  t.set_down_across_pad_mm = j.value("set_down_across_pad_mm", std::vector<double>{});
  t.set_down_slot = j.value("set_down_slot", std::vector<int>{});
  t.set_down_height_mm = j.value("set_down_height_mm", std::vector<double>{});
  t.set_down_yaw_deg = j.value("set_down_yaw_deg", std::vector<double>{});
  t.set_down_grasp_yaw_deg = j.value("set_down_grasp_yaw_deg", std::vector<double>{});
  t.set_down_carry_turn_deg = j.value("set_down_carry_turn_deg", std::vector<double>{});
  t.set_down_carry_azimuth_deg = j.value("set_down_carry_azimuth_deg", std::vector<double>{});
  t.set_down_taken_again_s = j.value("set_down_taken_again_s", std::vector<double>{});
  t.set_down_withdrawal_mm = j.value("set_down_withdrawal_mm", std::vector<double>{});
  t.set_down_suck_again_s = j.value("set_down_suck_again_s", std::vector<double>{});
  t.drops = j.value("drops", 0);
  t.slots = j.value("slots", 0);
  t.slots_filled = j.value("slots_filled", 0);
  t.slots_filled_most = j.value("slots_filled_most", 0);
  t.slots_lost = j.value("slots_lost", std::vector<std::string>{});
  t.slots_lost_s = j.value("slots_lost_s", std::vector<double>{});
  t.slots_lost_slot = j.value("slots_lost_slot", std::vector<int>{});
  t.slots_lost_nearest_mm = j.value("slots_lost_nearest_mm", std::vector<double>{});
  t.slots_lost_above_mm = j.value("slots_lost_above_mm", std::vector<double>{});
  t.slots_lost_aside_mm = j.value("slots_lost_aside_mm", std::vector<double>{});
  t.slots_lost_vz_mm_s = j.value("slots_lost_vz_mm_s", std::vector<double>{});
  t.slots_lost_vxy_mm_s = j.value("slots_lost_vxy_mm_s", std::vector<double>{});
  return t;
}

nlohmann::json summary_json(const SettingResult& r) {
  nlohmann::json failures = nlohmann::json::object();
  for (const char* c = kFailureClasses; *c; ++c) failures[std::string(1, *c)] = 0;
  for (const auto& [cls, n] : r.summary.failures) failures[std::string(1, cls)] = n;
  nlohmann::json j = {{"trials", r.summary.trials},
                      {"successes", r.summary.successes},
                      {"success_rate", r.summary.success_rate},
                      {"error_mm_mean", nullptr},
                      {"error_mm_std", nullptr},
                      {"failures", failures},
                      {"aborts", r.summary.aborts},
                      {"mean_inference_ms", r.mean_inference_ms},
                      {"max_inference_ms", r.max_inference_ms}};
  if (r.summary.error_mm_mean) j["error_mm_mean"] = *r.summary.error_mm_mean;
  if (r.summary.error_mm_std) j["error_mm_std"] = *r.summary.error_mm_std;
  // Where the first press of each trial landed (medians over the trials that
  // sucked at all): what a missed grasp (N) comes from.
  std::vector<double> lateral, height, tilt, best, approach_speed, approach_before, commanded;
  int central = 0, central_sealed = 0, lifted = 0, lifted_sealed = 0, pressed = 0;
  std::vector<double> lowest, lowest_commanded, set_down_lateral, set_down_height, set_down_yaw, grasp_yaw;
  std::vector<double> withdrawal;
  int sucked_again = 0;
  int drops = 0, slots = 0, slots_filled = 0, slots_filled_most = 0;
  std::map<std::string, int> slots_lost;
  for (const TrialResult& t : r.trials) {
    for (const std::string& cause : t.slots_lost) ++slots_lost[cause];
    slots += t.slots;
    slots_filled += t.slots_filled;
    slots_filled_most += t.slots_filled_most;
    set_down_lateral.insert(set_down_lateral.end(), t.set_down_lateral_mm.begin(), t.set_down_lateral_mm.end());
    set_down_height.insert(set_down_height.end(), t.set_down_height_mm.begin(), t.set_down_height_mm.end());
    set_down_yaw.insert(set_down_yaw.end(), t.set_down_yaw_deg.begin(), t.set_down_yaw_deg.end());
    grasp_yaw.insert(grasp_yaw.end(), t.set_down_grasp_yaw_deg.begin(), t.set_down_grasp_yaw_deg.end());
    for (const double mm : t.set_down_withdrawal_mm)
      if (mm >= 0) withdrawal.push_back(mm);  // -1: the trial ended within the second
    for (const double s : t.set_down_suck_again_s) sucked_again += s >= 0 ? 1 : 0;
    drops += t.drops;
    central += t.central_presses;
    central_sealed += t.central_presses_sealed;
    lifted += t.central_presses_lifted;
    lifted_sealed += t.central_presses_lifted_sealed;
    pressed += t.central_presses_pressed;
    lowest.insert(lowest.end(), t.central_press_lowest_mm.begin(), t.central_press_lowest_mm.end());
    lowest_commanded.insert(lowest_commanded.end(), t.central_press_lowest_commanded_mm.begin(),
                            t.central_press_lowest_commanded_mm.end());
    if (t.best_press_lateral_mm) best.push_back(*t.best_press_lateral_mm);
    if (t.first_press_lateral_mm) lateral.push_back(*t.first_press_lateral_mm);
    if (t.first_press_height_mm) height.push_back(*t.first_press_height_mm);
    if (t.first_press_tilt_deg) tilt.push_back(*t.first_press_tilt_deg);
    if (t.first_press_lateral_speed_mm_s) approach_speed.push_back(*t.first_press_lateral_speed_mm_s);
    if (t.first_press_lateral_before_mm) approach_before.push_back(*t.first_press_lateral_before_mm);
    if (t.first_press_lateral_commanded_mm) commanded.push_back(*t.first_press_lateral_commanded_mm);
  }
  j["first_press_lateral_mm_median"] = optional_json(median(lateral));
  j["first_press_height_mm_median"] = optional_json(median(height));
  j["first_press_tilt_deg_median"] = optional_json(median(tilt));
  j["best_press_lateral_mm_median"] = optional_json(median(best));
  j["first_press_lateral_speed_mm_s_median"] = optional_json(median(approach_speed));
  j["first_press_lateral_before_mm_median"] = optional_json(median(approach_before));
  j["first_press_lateral_commanded_mm_median"] = optional_json(median(commanded));
  // Totals over the trials: how often a press that could seal did.
  j["central_presses"] = central;
  j["central_presses_sealed"] = central_sealed;
  j["central_presses_lifted_clear"] = lifted;
  j["central_presses_lifted_clear_sealed"] = lifted_sealed;
  j["central_presses_pressed"] = pressed;
  // Medians over the central presses: short of the face, or stopped on it?
  j["central_press_lowest_mm_median"] = optional_json(median(lowest));
  j["central_press_lowest_commanded_mm_median"] = optional_json(median(lowest_commanded));
  // Where the carried blocks were let go: aim (lateral, yaw) and drop height.
  j["set_downs"] = set_down_lateral.size();
  j["set_down_lateral_mm_median"] = optional_json(median(set_down_lateral));
  j["set_down_height_mm_median"] = optional_json(median(set_down_height));
  j["set_down_yaw_deg_median"] = optional_json(median(set_down_yaw));
  j["set_down_grasp_yaw_deg_median"] = optional_json(median(grasp_yaw));
  j["drops"] = drops;
  // What the cup did in the second after each let-go (SetDownGeometry).
  j["set_down_withdrawal_mm_median"] = optional_json(median(withdrawal));
  j["set_downs_sucked_again"] = sucked_again;
  // How far the structures got, summed over the trials (a failed P4 trial
  // with three blocks in their slots is not one that built nothing).
  j["slots"] = slots;
  j["slots_filled"] = slots_filled;
  j["slots_filled_most"] = slots_filled_most;
  j["slots_lost"] = slots_lost;  // by cause
  if (!r.abort_reaction_steps.empty()) {
    j["abort_reaction_steps_max"] =
        *std::max_element(r.abort_reaction_steps.begin(), r.abort_reaction_steps.end());
  }
  return j;
}

void write_contact_trace_png(const fs::path& path, const std::vector<TraceSample>& trace,
                             const std::string& title) {
  std::vector<double> t, v, regime, command;
  std::vector<double> abort_t;
  for (const auto& s : trace) {
    t.push_back(s.time_s);
    v.push_back(s.voltage_v);
    // Plot order bottom-up: unknown (-1), sealed 0 ... open 2 reads badly; use
    // the physical order of line vacuum: open (0), leaking (1), sealed (2).
    double level = -1;
    if (s.regime == ContactRegime::kOpen) level = 0;
    if (s.regime == ContactRegime::kLeaking) level = 1;
    if (s.regime == ContactRegime::kSealed) level = 2;
    regime.push_back(level);
    command.push_back(s.command == SuctionCode::kSuck ? 2.35 : -0.35);
    if (s.aborted_here) abort_t.push_back(s.time_s);
  }
  if (t.empty()) return;
  const clap_thresholds tau = clap_default_thresholds();
  viz::LinePlot volts(900, 300);
  volts.title(title + ": board signal").x_label("time (s)").y_label("volts");
  volts.y_range(-0.02, 0.32);  // headroom for the legend above the open-cup level
  volts.add_series("v_t", t, v, viz::colours::kBlue, 1.5);
  volts.add_hline(tau.tau_low_uv * 1e-6, "tau_l", viz::colours::kGreen);
  volts.add_hline(tau.tau_high_uv * 1e-6, "tau_h", viz::colours::kOrange);
  viz::LinePlot states(900, 300);
  states.title("decoded contact state (eq. 1) and suction command").x_label("time (s)");
  states.y_range(-1.5, 4.2);  // headroom: the legend sits above the sealed level, not over it
  states.y_ticks({{-1, "unknown"}, {0, "open"}, {1, "leaking"}, {2, "sealed"}});
  states.add_step_series("regime", t, regime, viz::colours::kGreen);
  states.add_step_series("suck (top) / release (bottom)", t, command, viz::colours::kPurple, 1.0);
  for (double a : abort_t)
    states.add_series("", {a, a}, {-1.4, 2.5}, viz::colours::kRed, 1.0);
  viz::Canvas top = volts.render();
  viz::Canvas bottom = states.render();
  viz::Canvas both(900, 600);
  both.blit(top.take(), 0, 0);
  both.blit(bottom.take(), 0, 300);
  if (!abort_t.empty()) both.text(8, 588, "red lines: chunk aborted (eq. 9)", viz::colours::kRed);
  both.save_png(path);
}

PolicyFactory::PolicyFactory(const PolicySource& source) : source_(source) {
  if (!source.expert) {
    policy::NativePolicy::Options opt;
    opt.threads = source.threads;
    opt.seed = source.seed;
    opt.noise_scale = source.noise_scale;
    opt.euler_steps = source.euler_steps;
    native_ = policy::NativePolicy::load(source.checkpoint, opt);
    variant_ = native_->variant().name;
    if (!source.variant_override.empty() && source.variant_override != variant_) {
      const auto& over = policy::variant_by_name(source.variant_override);
      const auto& own = native_->variant();
      // Only a runtime difference can be switched on a trained model.
      if (over.semantics != own.semantics || over.fusion != own.fusion)
        throw std::invalid_argument("variant '" + over.name + "' needs its own model; '" +
                                    source.checkpoint.string() + "' was trained as '" + own.name + "'");
      variant_ = over.name;
    }
  } else {
    variant_ = source.variant_override.empty() ? "full" : source.variant_override;
  }
}

PolicyFactory::~PolicyFactory() = default;

double PolicyFactory::fovea_zoom() const { return native_ ? native_->summary().model.fovea_zoom : 0.0; }

std::string PolicyFactory::method() const { return source_.expert ? "expert" : variant_; }

policy::Policy& PolicyFactory::for_robot(const sim::SimRobot& robot) {
  if (native_) return *native_;
  tasks::ExpertConfig cfg;
  cfg.seed = source_.seed;
  cfg.perception_error_m = source_.expert_perception_error_m;
  cfg.side_gap_m = source_.expert_side_gap_m;
  cfg.side_approach_m = source_.expert_side_approach_m;
  expert_ = std::make_unique<tasks::ScriptedExpert>(robot, cfg);
  return *expert_;
}

SettingResult evaluate_setting(const PolicySource& source, const SettingSpec& setting,
                               const ArtefactOptions& artefacts) {
  if (setting.trials < 1) throw std::invalid_argument("trials must be >= 1");
  if (setting.only_trial && (*setting.only_trial < 0 || *setting.only_trial >= setting.trials))
    throw std::invalid_argument("trial " + std::to_string(*setting.only_trial) + " is not one of the " +
                                std::to_string(setting.trials) + " trials (0 to " +
                                std::to_string(setting.trials - 1) + ")");
  const int trials_to_run = setting.only_trial ? 1 : setting.trials;
  PolicyFactory factory(source);
  const auto scenes = tasks::evaluation_scenes(setting.task, setting.colours, setting.trials,
                                               setting.seed);
  SettingResult out;
  const bool write = !artefacts.out_dir.empty();
  if (write) fs::create_directories(artefacts.out_dir);
  std::ofstream jsonl;
  if (write) jsonl.open(artefacts.out_dir / "trials.jsonl", std::ios::app);

  std::unique_ptr<Progress> progress;
  const std::string label = factory.method() + " " + sim::to_string(setting.task) + " " +
                            sim::to_string(setting.colours);
  if (artefacts.progress) progress = std::make_unique<Progress>(label, trials_to_run);

  double inference_total = 0;
  int chunks_total = 0;
  for (int i = 0; i < setting.trials; ++i) {
    if (setting.only_trial && i != *setting.only_trial) continue;
    const int run = static_cast<int>(out.trials.size());  // trials run before this one
    TrialOptions options;
    options.executor = executor_for_variant(factory.variant());
    options.executor.target_smoothing_s = setting.target_smoothing_s;
    options.executor.executed_steps = setting.executed_steps;
    options.executor.contact_steps = setting.contact_steps;
    options.executor.release_steps = setting.release_steps;
    options.max_seconds = trial_budget_s(setting.task) * setting.budget_scale;
    options.sim.image_width = options.sim.image_height = setting.image_size;
    options.sim.fovea_zoom = factory.fovea_zoom();
    options.sim_seed = derive_seed(setting.seed, "trial-" + std::to_string(i));

    const std::string stem = factory.method() + "_" + sim::to_string(setting.task) + "_" +
                             sim::to_string(setting.colours) + "_" + std::to_string(i);
    std::unique_ptr<render::Renderer> renderer;
    std::unique_ptr<viz::VideoWriter> video;
    TrialFrameHook hook;
    if (write && run < artefacts.video_trials) {
      const fs::path path = artefacts.out_dir / ("trial_" + stem + ".mp4");
      hook = [&, path](const sim::SimRobot& robot, const TraceSample& tick) {
        if (!renderer) {
          render::RenderOptions ro;
          ro.width = artefacts.video_width;
          ro.height = artefacts.video_height;
          renderer = std::make_unique<render::Renderer>(robot.model(), ro);
          video = std::make_unique<viz::VideoWriter>(path, 2 * ro.width + 4, ro.height, 30);
        }
        robot::Image frame = viz::side_by_side(renderer->rgb(robot.data(), sim::kHeadCamera),
                                               renderer->rgb(robot.data(), sim::kWristCamera), 4);
        viz::overlay_regime(frame, tick.time_s, tick.regime, 2);
        viz::draw_label(frame, 4, frame.height - 24,
                        std::string(to_string(tick.command)) + (tick.aborted_here ? "  ABORT" : ""),
                        tick.aborted_here ? viz::colours::kRed : viz::colours::kWhite,
                        viz::colours::kBlack, 0.6f, 2);
        video->write(frame);
      };
      out.videos.push_back(path);
    }

    TrialOutcome trial = run_trial(
        [&](const sim::SimRobot& robot) -> policy::Policy& { return factory.for_robot(robot); },
        scenes[i].spec, options, hook);
    if (video) video->close();
    trial.result.method = factory.method();
    trial.result.regime = setting.regime;
    if (write && run < artefacts.trace_trials) {
      const fs::path path = artefacts.out_dir / ("trace_" + stem + ".png");
      write_contact_trace_png(path, trial.trace,
                              factory.method() + " " + sim::to_string(setting.task) + " trial " +
                                  std::to_string(i));
      out.traces.push_back(path);
    }
    for (int s : trial.abort_reaction_steps) out.abort_reaction_steps.push_back(s);
    inference_total += trial.stats.inference_ms_total;
    chunks_total += trial.stats.chunks;
    out.max_inference_ms = std::max(out.max_inference_ms, trial.stats.inference_ms_max);
    if (jsonl.is_open()) jsonl << to_json(trial.result).dump() << "\n" << std::flush;
    out.trials.push_back(trial.result);
    if (progress) {
      const auto s = summarise(out.trials);
      progress->update(run + 1, "SR " + std::to_string(s.successes) + "/" +
                                  std::to_string(s.trials));
    }
  }
  if (progress) progress->finish();
  out.summary = summarise(out.trials);
  out.mean_inference_ms = chunks_total ? inference_total / chunks_total : 0.0;
  return out;
}

}  // namespace clap::eval
