// `clap eval`, `clap reproduce`, `clap demo`: closed-loop evaluation in
// simulation (src/eval), the whole study of the paper, and the main job.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "clap/common/files.h"
#include "clap/data/analysis.h"
#include "clap/eval/aim_probe.h"
#include "clap/eval/compare.h"
#include "clap/eval/dagger.h"
#include "clap/eval/evaluate.h"
#include "clap/eval/study.h"
#include "clap/eval/tables.h"
#include "clap/policy/native_policy.h"
#include "clap/viz/canvas.h"
#include "clap/viz/overlay.h"
#include "clap/viz/plot.h"
#include "command_registry.h"

namespace {

namespace fs = std::filesystem;
namespace eval = clap::eval;
using clap::cli::CommandError;

// The shipped default: a multi-task CLAP checkpoint trained in simulation.
constexpr const char* kShippedCheckpoint = "models/clap-multitask/checkpoint.pt";

// Looks for the shipped checkpoint beside the working directory, then beside
// the executable (build/clap -> ../models).
fs::path find_shipped_checkpoint() {
  if (fs::exists(kShippedCheckpoint)) return kShippedCheckpoint;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec)
    for (fs::path dir = exe.parent_path(); !dir.empty() && dir != dir.root_path();
         dir = dir.parent_path())
      if (fs::exists(dir / kShippedCheckpoint)) return dir / kShippedCheckpoint;
  return {};
}

// A task and a colour scheme by name; a bad name is the command's error.
std::pair<clap::sim::Task, clap::sim::Colours> parse_setting(const std::string& task, const std::string& colours) {
  try {
    return {clap::sim::task_from_string(task), clap::sim::colours_from_string(colours)};
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
}

struct EvalArgs {
  std::string checkpoint, task = "P2", colours = "mono", variant, regime = "multi", out;
  int trials = 20, videos = 0, image_size = 96, threads = 1;  // 1: the renderer shares the cores
  int trial = -1;  // -1: every trial
  int executed_steps = clap::policy::kExecutedSteps;
  int contact_steps = 0;
  int release_steps = 0;
  int euler_steps = 0;
  std::uint64_t seed = 0;
  bool expert = false, json = false;
  double budget_scale = 1.0, smoothing_s = clap::eval::kDefaultTargetSmoothingS;
  double noise_scale = 1.0;
  double perception_error_mm = 0.0;
  double side_gap_mm = 0.0, side_approach_mm = 0.0;
};

void run_eval(const EvalArgs& a) {
  if (a.expert == !a.checkpoint.empty())
    throw CommandError("give exactly one of --checkpoint CKPT or --expert");
  eval::PolicySource source;
  source.expert = a.expert;
  source.checkpoint = a.checkpoint.empty() ? fs::path() : clap::policy::checkpoint_file(a.checkpoint);
  source.variant_override = a.variant;
  source.threads = a.threads;
  source.seed = a.seed;
  if (!(a.noise_scale >= 0)) throw CommandError("--noise-scale must be >= 0");
  source.noise_scale = a.noise_scale;
  if (a.euler_steps < 0) throw CommandError("--euler-steps must be >= 0 (0: the checkpoint's)");
  source.euler_steps = a.euler_steps;
  if (!(a.perception_error_mm >= 0)) throw CommandError("--perception-error must be >= 0 mm");
  if (a.perception_error_mm > 0 && !a.expert) throw CommandError("--perception-error is the scripted expert's: give --expert");
  source.expert_perception_error_m = a.perception_error_mm * 1e-3;
  if (!(a.side_gap_mm >= 0)) throw CommandError("--side-gap must be >= 0 mm");
  if (!(a.side_approach_mm >= 0)) throw CommandError("--side-approach must be >= 0 mm");
  if (a.side_gap_mm > 0 && !a.expert) throw CommandError("--side-gap is the scripted expert's: give --expert");
  source.expert_side_gap_m = a.side_gap_mm * 1e-3;
  if (a.side_approach_mm > 0 && !a.expert) throw CommandError("--side-approach is the scripted expert's: give --expert");
  source.expert_side_approach_m = a.side_approach_mm * 1e-3;
  eval::SettingSpec setting;
  std::tie(setting.task, setting.colours) = parse_setting(a.task, a.colours);
  setting.trials = a.trials;
  setting.seed = a.seed;
  setting.regime = a.regime;
  setting.image_size = a.image_size;
  if (!(a.smoothing_s >= 0)) throw CommandError("--smoothing must be >= 0 seconds");
  setting.target_smoothing_s = a.smoothing_s;
  setting.budget_scale = a.budget_scale;
  if (a.executed_steps < 1 || a.executed_steps > clap::policy::kChunkSize)
    throw CommandError("--executed-steps must be in [1, " + std::to_string(clap::policy::kChunkSize) + "]");
  setting.executed_steps = a.executed_steps;
  if (a.contact_steps < 0 || a.contact_steps > a.executed_steps)
    throw CommandError("--contact-steps must be in [0, --executed-steps]");
  setting.contact_steps = a.contact_steps;
  if (a.release_steps != 0 && (a.release_steps <= a.executed_steps || a.release_steps > clap::policy::kChunkSize))
    throw CommandError("--release-steps must be 0 (off) or in (--executed-steps, " +
                       std::to_string(clap::policy::kChunkSize) + "]");
  setting.release_steps = a.release_steps;
  if (a.trial >= 0) setting.only_trial = a.trial;  // evaluate_setting checks it is one of the trials
  eval::ArtefactOptions art;
  art.out_dir = a.out;
  art.video_trials = a.videos;
  art.progress = !a.json;
  eval::SettingResult r;
  try {
    r = eval::evaluate_setting(source, setting, art);
  } catch (const clap::policy::CheckpointError& e) {
    throw CommandError(e.what());
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  nlohmann::json summary = eval::summary_json(r);
  summary["task"] = a.task;
  summary["colours"] = a.colours;
  summary["method"] = r.trials.empty() ? "" : r.trials.front().method;
  summary["seed"] = a.seed;
  if (!a.out.empty()) {
    nlohmann::json config = {{"checkpoint", a.checkpoint}, {"expert", a.expert},
                             {"task", a.task},             {"colours", a.colours},
                             {"trials", a.trials},         {"seed", a.seed},
                             {"trial", a.trial >= 0 ? nlohmann::json(a.trial) : nlohmann::json()},
                             {"variant", a.variant},       {"regime", a.regime},
                             {"image_size", a.image_size}, {"budget_scale", a.budget_scale},
                             {"target_smoothing_s", a.smoothing_s},
                             {"noise_scale", a.noise_scale},
                             {"perception_error_mm", a.perception_error_mm},
                             {"side_gap_mm", a.side_gap_mm},
                             {"side_approach_mm", a.side_approach_mm},
                             {"executed_steps", a.executed_steps},
                             {"contact_steps", a.contact_steps},
                             {"release_steps", a.release_steps},
                             {"euler_steps", a.euler_steps}};
    clap::write_text_atomically(fs::path(a.out) / "config.json", config.dump(2) + "\n");
    clap::write_text_atomically(fs::path(a.out) / "summary.json", summary.dump(2) + "\n");
  }
  if (a.json) {
    std::cout << summary.dump() << "\n";
    return;
  }
  std::printf("%s %s %s: %d/%d succeeded (%.0f %%)", summary["method"].get<std::string>().c_str(),
              a.task.c_str(), a.colours.c_str(), r.summary.successes, r.summary.trials,
              100 * r.summary.success_rate);
  if (r.summary.error_mm_mean)
    std::printf(", error %.2f +- %.2f mm", *r.summary.error_mm_mean, *r.summary.error_mm_std);
  std::printf(", %d aborts, inference %.1f ms mean\n", r.summary.aborts, r.mean_inference_ms);
  for (const auto& [cls, n] : r.summary.failures) std::printf("  failures %c: %d\n", cls, n);
  // Why grasps miss: presses where a seal was possible, and how low they went.
  std::printf("  central presses %d: pressed %d, sealed %d", summary["central_presses"].get<int>(),
              summary["central_presses_pressed"].get<int>(), summary["central_presses_sealed"].get<int>());
  if (!summary["central_press_lowest_mm_median"].is_null())
    std::printf("; lowest lip %+.1f mm over the face, targets %+.1f mm (medians)",
                summary["central_press_lowest_mm_median"].get<double>(),
                summary["central_press_lowest_commanded_mm_median"].get<double>());
  std::printf("\n");
  // Why structures fail once grasps hold: where the blocks were let go.
  std::printf("  set-downs %d, drops under suction %d", summary["set_downs"].get<int>(), summary["drops"].get<int>());
  if (!summary["set_down_lateral_mm_median"].is_null())
    std::printf("; let go %.1f mm from the nearest slot, %+.1f mm above it, %.1f deg off its yaw "
                "(picked up %.1f deg off; medians)",
                summary["set_down_lateral_mm_median"].get<double>(), summary["set_down_height_mm_median"].get<double>(),
                summary["set_down_yaw_deg_median"].get<double>(),
                summary["set_down_grasp_yaw_deg_median"].get<double>());
  if (!summary["set_down_withdrawal_mm_median"].is_null())
    std::printf("; in the second after each, the lip rose a median %.1f mm, and suction came back within it "
                "after %d of them",
                summary["set_down_withdrawal_mm_median"].get<double>(), summary["set_downs_sucked_again"].get<int>());
  std::printf("\n");
  for (const auto& v : r.videos) std::printf("  video: %s\n", v.c_str());
  for (const auto& t : r.traces) std::printf("  contact trace: %s\n", t.c_str());
}

// "P2,P4" -> {"P2", "P4"}; empty items dropped.
std::vector<std::string> split_commas(const std::string& list) {
  std::vector<std::string> out;
  std::stringstream in(list);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

struct DemoArgs {
  std::string checkpoint, out = "out/demo", tasks = "P2,P4";
  int trials = 1, threads = 1;
  std::uint64_t seed = 7;
};

void run_demo(const DemoArgs& a) {
  const fs::path ckpt = a.checkpoint.empty() ? find_shipped_checkpoint()
                                             : clap::policy::checkpoint_file(a.checkpoint);
  if (ckpt.empty() || !fs::exists(ckpt))
    throw CommandError(std::string("no CLAP checkpoint found (looked for ") + kShippedCheckpoint +
                       "); pass --checkpoint, or train one with `clap reproduce --preset quick`");
  std::printf("CLAP demo: multi-task checkpoint %s\n", ckpt.c_str());
  std::ostringstream table;
  table << "| task | trial | success | error (mm) | failure | aborts | sim s |\n"
        << "| --- | ---: | --- | ---: | --- | ---: | ---: |\n";
  std::vector<fs::path> videos, traces;
  for (const std::string& task : split_commas(a.tasks)) {
    eval::PolicySource source;
    source.checkpoint = ckpt;
    source.threads = a.threads;
    source.seed = a.seed;
    eval::SettingSpec setting;
    try {
      setting.task = clap::sim::task_from_string(task);
    } catch (const std::invalid_argument& e) {
      throw CommandError(e.what());
    }
    setting.trials = a.trials;
    setting.seed = a.seed;
    eval::ArtefactOptions art;
    art.out_dir = a.out;
    art.video_trials = a.trials;
    art.trace_trials = a.trials;
    const eval::SettingResult r = eval::evaluate_setting(source, setting, art);
    for (size_t i = 0; i < r.trials.size(); ++i) {
      const auto& t = r.trials[i];
      // Error only for successes, as the paper reports it (Table I).
      char err[32] = "-";
      if (t.success) std::snprintf(err, sizeof err, "%.2f", t.error_mm);
      char row[256];
      std::snprintf(row, sizeof row, "| %s | %zu | %s | %s | %c | %d | %.1f |\n", t.task.c_str(), i,
                    t.success ? "yes" : "no", err, t.failure_class, t.aborts, t.sim_seconds);
      table << row;
    }
    videos.insert(videos.end(), r.videos.begin(), r.videos.end());
    traces.insert(traces.end(), r.traces.begin(), r.traces.end());
  }
  clap::write_text_atomically(fs::path(a.out) / "results.md", table.str());
  std::printf("\n%s\n", table.str().c_str());
  for (const auto& v : videos) std::printf("video:         %s\n", v.c_str());
  for (const auto& t : traces) std::printf("contact trace: %s\n", t.c_str());
  std::printf("table:         %s\n", (fs::path(a.out) / "results.md").c_str());
}

struct AimProbeArgs {
  std::string checkpoint, task = "P1", colours = "mono", out, move = "cup", phase = "press";
  bool expert = false;
  int scenes = 10, lead = 10, threads = 1, set_down = 1, release_steps = 0;
  double offset_mm = 15.0, closed_loop_s = 0.0;
  std::uint64_t seed = 0;
};

// What the policy saw at each probed hover of the first `scenes` scenes: a
// row per scene and camera, a column per move, at twice the policy's pixels.
void write_probe_views(const fs::path& path, const std::vector<eval::AimProbeSample>& samples, int scenes) {
  constexpr int kScale = 2, kGap = 4, kLabelWidth = 96;
  std::vector<std::vector<const eval::AimProbeSample*>> by_scene;
  for (const auto& s : samples) {
    if (s.scene >= scenes) continue;
    if (by_scene.empty() || by_scene.back().front()->scene != s.scene) by_scene.push_back({});
    by_scene.back().push_back(&s);
  }
  if (by_scene.empty() || by_scene.front().front()->head.empty()) return;
  const int cell = kScale * by_scene.front().front()->head.width;
  std::size_t columns = 0;
  for (const auto& row : by_scene) columns = std::max(columns, row.size());
  using View = clap::robot::Image eval::AimProbeSample::*;
  const std::vector<std::pair<const char*, View>> cameras = {
      {"head", &eval::AimProbeSample::head}, {"fovea", &eval::AimProbeSample::fovea}, {"wrist", &eval::AimProbeSample::wrist}};
  int rows = 0;
  for (const auto& row : by_scene)
    for (const auto& [name, view] : cameras) rows += !((*row.front()).*view).empty();
  clap::viz::Canvas sheet(kLabelWidth + static_cast<int>(columns) * (cell + kGap), rows * (cell + kGap) + 14,
                          clap::viz::colours::kWhite);
  int y = 14;
  for (const auto& row : by_scene) {
    for (const auto& [name, view] : cameras) {
      if (((*row.front()).*view).empty()) continue;
      sheet.text(4, y + cell / 2 - 8, "scene " + std::to_string(row.front()->scene) + "\n" + name, clap::viz::colours::kBlack);
      for (std::size_t c = 0; c < row.size(); ++c) {
        const clap::robot::Image& image = (*row[c]).*view;
        if (image.empty()) continue;
        clap::robot::Image up = clap::viz::upscale(image, std::max(1, cell / image.width));
        char label[48];
        std::snprintf(label, sizeof label, "%+.0f %+.0f mm", 1e3 * row[c]->offset.x, 1e3 * row[c]->offset.y);
        clap::viz::draw_label(up, 2, 2, row[c]->moved() ? label : "as the expert", clap::viz::colours::kWhite);
        sheet.blit(up, kLabelWidth + static_cast<int>(c) * (cell + kGap), y);
      }
      y += cell + kGap;
    }
  }
  sheet.text(4, 2, "what the policy saw: a column per move (x, y), a row per scene and camera", clap::viz::colours::kBlack);
  sheet.save_png(path);
}

// eval::probe_aim: where the policy plans the press (or the set-down) from
// the expert's hover and from it moved sideways; prints each hover and the medians.
void run_aim_probe(const AimProbeArgs& a) {
  if (a.expert == !a.checkpoint.empty()) throw CommandError("give exactly one of --checkpoint CKPT or --expert");
  if (!(a.offset_mm > 0)) throw CommandError("--offset must be > 0 mm");
  eval::AimProbeSpec spec;
  spec.phase = eval::aim_phase_from_string(a.phase);
  const bool set_down = spec.phase == eval::AimPhase::kSetDown;
  if (set_down && a.move == "block") throw CommandError("--phase set-down moves the cup, the slot or the structure (--move cup|slot|structure)");
  if (!set_down && (a.move == "slot" || a.move == "structure"))
    throw CommandError("--move " + a.move + " probes the set-down (--phase set-down)");
  // The expert re-plans at its hover gate, so its first chunk from a carry plans no let-go.
  if (set_down && a.expert) throw CommandError("--phase set-down probes a checkpoint: the expert plans its let-go only at its next chunk");
  if (a.closed_loop_s > 0 && !set_down) throw CommandError("--closed-loop runs the set-down (--phase set-down)");
  std::tie(spec.task, spec.colours) = parse_setting(a.task, a.colours);
  spec.scenes = a.scenes;
  spec.seed = a.seed;
  spec.lead = a.lead;
  spec.set_down = a.set_down;
  spec.offset_m = a.offset_mm * 1e-3;
  spec.move = eval::aim_move_from_string(a.move);
  const bool block = spec.move == eval::AimMove::kBlock;
  const bool slot = spec.move == eval::AimMove::kSlot || spec.move == eval::AimMove::kStructure;
  const bool structure = spec.move == eval::AimMove::kStructure;
  eval::PolicySource source;
  source.expert = a.expert;
  source.checkpoint = a.checkpoint.empty() ? fs::path() : clap::policy::checkpoint_file(a.checkpoint);
  source.threads = a.threads;
  source.seed = a.seed;
  std::unique_ptr<eval::PolicyFactory> factory;
  try {
    factory = std::make_unique<eval::PolicyFactory>(source);
  } catch (const clap::policy::CheckpointError& e) {
    throw CommandError(e.what());
  }
  const std::string name = factory->native() ? factory->native()->info().name : factory->method();
  if (factory->native()) spec.sim.image_width = spec.sim.image_height = factory->native()->summary().model.image_size;
  spec.sim.fovea_zoom = factory->fovea_zoom();
  spec.closed_loop_s = a.closed_loop_s;
  spec.executor = eval::executor_for_variant(factory->variant());  // as clap eval runs it
  spec.executor.target_smoothing_s = eval::kDefaultTargetSmoothingS;
  if (a.release_steps != 0) {
    if (!(a.closed_loop_s > 0)) throw CommandError("--release-steps runs the set-down through the executor: give --closed-loop S");
    if (a.release_steps <= spec.executor.executed_steps || a.release_steps > clap::policy::kChunkSize)
      throw CommandError("--release-steps must be 0 (off) or in (" + std::to_string(spec.executor.executed_steps) + ", " +
                         std::to_string(clap::policy::kChunkSize) + "]");
    spec.executor.release_steps = a.release_steps;
  }
  const eval::PolicyProvider provider = [&](const clap::sim::SimRobot& robot) -> clap::policy::Policy& {
    return factory->for_robot(robot);
  };
  spec.keep_views = !a.out.empty();
  const eval::AimProbeResult r = eval::probe_aim(provider, spec);
  if (set_down) {
    char what[160];
    if (a.closed_loop_s > 0)
      std::snprintf(what, sizeof what, "the let-go, run closed loop for up to %.1f s (the held block's centre on the "
                    "tick before the executed command released it; let_go_step: that tick)", a.closed_loop_s);
    else
      std::snprintf(what, sizeof what, "the planned let-go (where the chunk's first releasing step puts the held "
                    "block's centre)");
    std::printf("# %s, %s %s: %s from the expert's carry %d frames before its let-go %d, and with %s moved %.0f mm "
                "along +-x and +-y; mm from the slot's centre as it lies (cup_x, cup_y: the held block's)\n",
                name.c_str(), a.task.c_str(), a.colours.c_str(), what, a.lead, a.set_down,
                structure ? "the pad and the block the slot rests on"
                : slot    ? "the slot (the pad, or the block it rests on)"
                          : "the cup, block held,",
                a.offset_mm);
    std::printf("# scene  move_x  move_y   cup_x   cup_y  let_go_step  let_go_x  let_go_y  let_go_lateral\n");
  } else {
    std::printf("# %s, %s %s: the planned press (the chunk's first sucking target) from the expert's hover %d "
                "frames before its first press, and with %s moved %.0f mm along +-x and +-y; mm from the face "
                "centre as it lies\n", name.c_str(), a.task.c_str(), a.colours.c_str(), a.lead,
                block ? "the pressed block" : "the cup", a.offset_mm);
    std::printf("# scene  move_x  move_y   cup_x   cup_y  press_step  press_x  press_y  press_lateral\n");
  }
  std::ostringstream jsonl;
  for (const auto& s : r.samples) {
    std::printf("%7d %7.1f %7.1f %7.1f %7.1f", s.scene, 1e3 * s.offset.x, 1e3 * s.offset.y, 1e3 * s.cup.x, 1e3 * s.cup.y);
    if (s.planned_press)
      std::printf(" %11d %8.1f %8.1f %14.1f\n", s.press_step, 1e3 * s.press.x, 1e3 * s.press.y,
                  1e3 * std::hypot(s.press.x, s.press.y));
    else
      std::printf(" %11s\n", "none");
    jsonl << nlohmann::json{{"scene", s.scene}, {"move_mm", {1e3 * s.offset.x, 1e3 * s.offset.y}},
                            {"cup_mm", {1e3 * s.cup.x, 1e3 * s.cup.y, 1e3 * s.cup.z}},
                            {"planned_press", s.planned_press}, {"press_step", s.press_step},
                            {"press_mm", {1e3 * s.press.x, 1e3 * s.press.y, 1e3 * s.press.z}}}
                 .dump()
          << "\n";
  }
  const auto scaled = [](std::vector<double> v) {
    for (auto& x : v) x *= 1e3;
    return clap::data::quartiles(std::move(v));
  };
  const auto unmoved = scaled(r.press_lateral(false)), moved = scaled(r.press_lateral(true));
  const auto follow = clap::data::quartiles(r.follow());
  const char* planned = set_down ? "let-go" : "press";
  std::printf("# planned %s from the %s centre (median, q25-q75): from the hover %.1f mm (%.1f-%.1f, %zu "
              "%ss), moved %.1f mm (%.1f-%.1f, %zu)\n",
              planned, set_down ? "slot's" : "face", unmoved.median, unmoved.q25, unmoved.q75, unmoved.count, planned,
              moved.median, moved.q25, moved.q75, moved.count);
  std::printf("# follow (%s): median %.2f (%.2f-%.2f, %zu moves); %d scenes without a %s to probe, %d moves %s\n",
              set_down && slot ? "1: the let-go moves with the slot, it aims; 0: it stays below the cup"
              : set_down       ? "1: the let-go moves with the arm, it sets down below itself; 0: it stays on the slot"
              : block          ? "1: the press moves with the block, it aims; 0: it stays below the cup"
                       : "1: the press moves with the arm, 0: it stays on the block",
              follow.median, follow.q25, follow.q75, follow.count, r.scenes_without_press, planned, r.unreachable,
              set_down && slot ? "that pushed another block, did not take, or lost the block"
              : set_down       ? "out of reach or the block lost"
              : block          ? "into another block"
                               : "out of reach");
  if (!a.out.empty()) {
    const fs::path out(a.out);
    fs::create_directories(out);
    clap::write_text_atomically(out / "samples.jsonl", jsonl.str());
    write_probe_views(out / "views.png", r.samples, 3);
    nlohmann::json config = {{"checkpoint", a.checkpoint}, {"expert", a.expert}, {"task", a.task},
                                   {"colours", a.colours},       {"scenes", a.scenes}, {"seed", a.seed},
                                   {"lead", a.lead},             {"offset_mm", a.offset_mm},
                                   {"move", a.move},             {"phase", a.phase},
                                   {"settle_s", spec.settle_s}};
    if (set_down) config["move_s"] = spec.move_s, config["set_down"] = a.set_down;
    if (a.closed_loop_s > 0)
      config["closed_loop_s"] = a.closed_loop_s, config["target_smoothing_s"] = spec.executor.target_smoothing_s,
      config["executed_steps"] = spec.executor.executed_steps, config["abort"] = spec.executor.abort_enabled,
      config["release_steps"] = spec.executor.release_steps;
    clap::write_text_atomically(out / "config.json", config.dump(2) + "\n");
    const nlohmann::json summary = {{"press_lateral_mm_median", unmoved.median},
                                    {"moved_press_lateral_mm_median", moved.median},
                                    {"follow_median", follow.median},
                                    {"follow_q25", follow.q25},
                                    {"follow_q75", follow.q75},
                                    {"moves", follow.count},
                                    {"scenes_without_press", r.scenes_without_press},
                                    {"unreachable", r.unreachable}};
    clap::write_text_atomically(out / "summary.json", summary.dump(2) + "\n");
  }
}

struct PerceptionSweepArgs {
  std::string tasks = "P1,P2,P4", errors = "0,2,4,6,8,10,12,15,20", colours = "mono", out;
  int trials = 20;
  std::uint64_t seed = 0;
  double side_gap_mm = 0.0, side_approach_mm = 0.0;
};

// The scripted expert given a perception error of each size in turn
// (tasks::ExpertConfig::perception_error_m): how precisely must a policy see
// where the blocks and the pad are for the tasks to succeed?
void run_perception_sweep(const PerceptionSweepArgs& a) {
  if (a.out.empty()) throw CommandError("--out is required");
  std::vector<double> errors_mm;
  for (const auto& e : split_commas(a.errors)) {
    char* end = nullptr;
    const double v = std::strtod(e.c_str(), &end);
    if (end == e.c_str() || *end != '\0' || !(v >= 0))
      throw CommandError("--errors: '" + e + "' is not a size in mm >= 0");
    errors_mm.push_back(v);
  }
  if (errors_mm.empty()) throw CommandError("--errors lists no size");
  if (!(a.side_gap_mm >= 0)) throw CommandError("--side-gap must be >= 0 mm");
  eval::SettingSpec base;
  try {
    base.colours = clap::sim::colours_from_string(a.colours);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  base.trials = a.trials;
  base.seed = a.seed;
  base.image_size = 0;  // the expert reads poses and pressure, no camera
  const auto tasks = split_commas(a.tasks);
  const fs::path out(a.out);
  fs::create_directories(out);
  std::ostringstream csv;
  csv << "task,perception_error_mm,trials,successes,success_rate,set_down_lateral_mm_median\n";
  clap::viz::LinePlot plot(800, 450);
  plot.title("Expert seeing off by an error: " + std::to_string(a.trials) + " trials a point, seed " +
             std::to_string(a.seed))
      .x_label("perception error, mm (Gaussian per axis, per object)")
      .y_label("success %")
      .y_range(0, 100);
  std::printf("| task | error (mm) | success | set-down from slot (mm, median) |\n|---|---|---|---|\n");
  for (std::size_t ti = 0; ti < tasks.size(); ++ti) {
    eval::SettingSpec setting = base;
    try {
      setting.task = clap::sim::task_from_string(tasks[ti]);
    } catch (const std::invalid_argument& e) {
      throw CommandError(e.what());
    }
    std::vector<double> rates;
    for (const double e : errors_mm) {
      eval::PolicySource source;
      source.expert = true;
      source.seed = a.seed;
      source.expert_perception_error_m = e * 1e-3;
      source.expert_side_gap_m = a.side_gap_mm * 1e-3;
      source.expert_side_approach_m = a.side_approach_mm * 1e-3;
      eval::ArtefactOptions quiet;
      quiet.progress = false;  // one table row a point instead
      const auto r = eval::evaluate_setting(source, setting, quiet);
      const auto summary = eval::summary_json(r);
      const auto& set_down = summary["set_down_lateral_mm_median"];
      char row[160];
      std::snprintf(row, sizeof row, "%s,%g,%d,%d,%.4f,%s\n", tasks[ti].c_str(), e, r.summary.trials,
                    r.summary.successes, r.summary.success_rate,
                    set_down.is_null() ? "" : std::to_string(set_down.get<double>()).c_str());
      csv << row;
      std::printf("| %s | %g | %d/%d | %s |\n", tasks[ti].c_str(), e, r.summary.successes, r.summary.trials,
                  set_down.is_null() ? "-" : std::to_string(set_down.get<double>()).substr(0, 5).c_str());
      std::fflush(stdout);
      rates.push_back(100 * r.summary.success_rate);
    }
    plot.add_series(tasks[ti], errors_mm, rates, clap::viz::series_colour(static_cast<int>(ti)));
  }
  clap::write_text_atomically(out / "sweep.csv", csv.str());
  plot.save_png(out / "sweep.png");
  const nlohmann::json config = {{"tasks", a.tasks}, {"errors_mm", errors_mm}, {"colours", a.colours},
                                 {"trials", a.trials}, {"seed", a.seed}, {"side_gap_mm", a.side_gap_mm},
                                 {"side_approach_mm", a.side_approach_mm}};
  clap::write_text_atomically(out / "config.json", config.dump(2) + "\n");
  std::printf("\nsweep: %s, %s\n", (out / "sweep.csv").c_str(), (out / "sweep.png").c_str());
}

struct ReproduceArgs {
  std::string preset = "smoke", out, only;
  bool force = false;
  int threads = 2;
  std::uint64_t seed = 0;
};

void run_reproduce(const ReproduceArgs& a) {
  eval::StudyOptions o;
  try {
    o.preset = eval::study_preset(a.preset);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  o.preset.seed = a.seed;
  o.out_dir = a.out.empty() ? fs::path("out") / ("reproduce-" + a.preset) : fs::path(a.out);
  o.only_stage = a.only;
  o.force = a.force;
  o.threads = a.threads;
  const eval::StudyReport r = eval::run_study(o);
  std::printf("%d stage(s) run, %d already done; %zu trials\n", r.stages_run, r.stages_skipped,
              r.trials.size());
  if (!r.report_md.empty()) std::printf("%s\n", clap::read_text(r.report_md).c_str());
}

struct DaggerArgs {
  std::string preset = "round", lead, base_data, validation, out, tasks;
  int rounds = 1, threads = 2;
  int pick_takeovers = -1, place_takeovers = -1, trials = -1;
  int lead_executed_steps = 0, lead_release_steps = -1, takeover_links = 0;
  std::int64_t steps = 0;
  double lr = 0.0;
  std::uint64_t seed = 0;
  bool bf16 = false, force = false;
};

void run_dagger_rounds(const DaggerArgs& a) {
  eval::DaggerOptions o;
  try {
    o.preset = eval::dagger_preset(a.preset);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  if (!a.tasks.empty()) o.preset.tasks = split_commas(a.tasks);
  if (o.preset.tasks.empty()) throw CommandError("--tasks: give at least one of P1, P2, P4");
  for (const auto& t : o.preset.tasks) parse_setting(t, "mono");
  if (a.pick_takeovers >= 0) o.preset.pick_takeovers = a.pick_takeovers;
  if (a.place_takeovers >= 0) o.preset.place_takeovers = a.place_takeovers;
  if (o.preset.pick_takeovers + o.preset.place_takeovers == 0)
    throw CommandError("a round needs takeovers: --pick-takeovers or --place-takeovers > 0");
  if (a.trials >= 0) o.preset.trials = a.trials;
  if (a.steps > 0) o.preset.steps = a.steps;
  if (a.lr > 0) o.preset.lr = a.lr;
  if (a.bf16) o.preset.fp32 = false;
  if (a.lead_executed_steps > 0) o.preset.lead_executed_steps = a.lead_executed_steps;
  if (a.lead_release_steps >= 0) o.preset.lead_release_steps = a.lead_release_steps;
  if (a.takeover_links > 0) o.preset.takeover_links = a.takeover_links;
  o.lead = a.lead;
  o.base_data = a.base_data;
  o.validation = a.validation;
  o.out_dir = a.out;
  o.rounds = a.rounds;
  o.seed = a.seed;
  o.threads = a.threads;
  o.force = a.force;
  eval::DaggerReport r;
  try {
    r = eval::run_dagger(o);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  } catch (const clap::policy::CheckpointError& e) {
    throw CommandError(e.what());
  }
  std::printf("%d stage(s) run, %d already done\n", r.stages_run, r.stages_skipped);
  std::printf("%s\n", clap::read_text(r.report_md).c_str());
}

// Each run is NAME=DIR[,DIR...] (or a bare DIR, named by itself): the trials
// of every trials.jsonl under its folders, pooled.
void run_compare(const std::vector<std::string>& runs) {
  std::vector<eval::RunDigest> digests;
  for (const std::string& run : runs) {
    const auto eq = run.find('=');
    const std::string name = eq == std::string::npos ? run : run.substr(0, eq);
    std::string folders = eq == std::string::npos ? run : run.substr(eq + 1);
    if (name.empty() || folders.empty()) throw CommandError("'" + run + "': give a run as NAME=DIR[,DIR...] or DIR");
    std::vector<eval::TrialResult> trials;
    std::istringstream list(folders);
    for (std::string dir; std::getline(list, dir, ',');) {
      if (dir.empty()) continue;
      try {
        for (auto& t : eval::read_trials_under(dir)) trials.push_back(std::move(t));
      } catch (const std::runtime_error& e) {
        throw CommandError(e.what());
      }
    }
    digests.push_back(eval::digest_run(name, trials));
  }
  std::printf("%s", eval::comparison_markdown(digests).c_str());
}

}  // namespace

CLAP_REGISTER_COMMANDS(eval, [](CLI::App& app) {
  {
    static EvalArgs a;
    auto* c = app.add_subcommand("eval", "Evaluate a policy on one setting in simulation (Sec. IV-A)");
    c->add_option("--checkpoint", a.checkpoint, "native policy checkpoint (file or training folder)");
    c->add_flag("--expert", a.expert, "evaluate the scripted expert instead");
    c->add_option("--task", a.task, "P1, P2 or P4")->capture_default_str();
    c->add_option("--colours", a.colours, "mono or poly")->capture_default_str();
    c->add_option("--trials", a.trials, "scenes from the evaluation-pose generator")
        ->capture_default_str()->check(CLI::PositiveNumber);
    c->add_option("--seed", a.seed, "scene and simulator seed")->capture_default_str();
    c->add_option("--variant", a.variant, "runtime variant (e.g. no-interrupt over a full model)");
    c->add_option("--regime", a.regime, "label for Table I: single or multi")->capture_default_str();
    c->add_option("--out", a.out, "write trials.jsonl, summary.json, traces, videos here");
    c->add_option("--videos", a.videos, "first N trials run get an MP4 (needs --out)")->capture_default_str();
    c->add_option("--trial", a.trial,
                  "run only this trial (0-based) of the --trials scenes, exactly as it runs among them: to film "
                  "one (--videos 1) or look again")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--image-size", a.image_size, "camera pixels given to the policy")->capture_default_str();
    c->add_option("--budget-scale", a.budget_scale, "scale the task's time budget")->capture_default_str();
    c->add_option("--smoothing", a.smoothing_s,
                  "time constant (s) of the low-pass on the joint targets, 0 = off")->capture_default_str();
    c->add_option("--noise-scale", a.noise_scale,
                  "flow starting-noise scale (1: sample the policy; 0: its deterministic chunk)")
        ->capture_default_str();
    c->add_option("--euler-steps", a.euler_steps, "flow integration steps (0: the checkpoint's own)")
        ->capture_default_str();
    c->add_option("--executed-steps", a.executed_steps,
                  "steps of each chunk run before re-inferring (the paper's K/2)")
        ->capture_default_str();
    c->add_option("--contact-steps", a.contact_steps,
                  "re-plan near contact: a chunk whose suction command changes later than this many steps "
                  "into its executed steps runs only this many (0: off, the paper's executor)")
        ->capture_default_str();
    c->add_option("--release-steps", a.release_steps,
                  "with few --executed-steps: a chunk that plans a release past them, within this many steps, "
                  "runs through the release before re-inferring (0: off, the paper's executor)")
        ->capture_default_str();
    c->add_option("--perception-error", a.perception_error_mm,
                  "with --expert: each block and the goal layout seen this far off (mm, Gaussian per axis, "
                  "fixed per trial), to ask how precisely a policy must see")
        ->capture_default_str();
    c->add_option("--side-gap", a.side_gap_mm,
                  "with --expert: aim P4's side-by-side slots this far apart (mm), so that a set-down that errs "
                  "towards the block beside does not land on its edge")
        ->capture_default_str();
    c->add_option("--side-approach", a.side_approach_mm,
                  "with --expert: bring a block down this far (mm) outside a P4 slot with a block beside it, "
                  "and move it in at the hover")
        ->capture_default_str();
    c->add_option("--threads", a.threads, "torch threads")->capture_default_str();
    c->add_flag("--json", a.json, "print the summary as one JSON object");
    c->callback([] { run_eval(a); });
  }
  {
    static DemoArgs a;
    auto* c = app.add_subcommand("demo", "Closed-loop CLAP in simulation on P2 and P4: video, contact trace, table");
    c->add_option("--checkpoint", a.checkpoint, "default: the shipped multi-task checkpoint");
    c->add_option("--out", a.out, "output folder")->capture_default_str();
    c->add_option("--tasks", a.tasks, "comma-separated tasks")->capture_default_str();
    c->add_option("--trials", a.trials, "trials per task")->capture_default_str();
    c->add_option("--seed", a.seed, "scene seed")->capture_default_str();
    c->add_option("--threads", a.threads, "torch threads")->capture_default_str();
    c->callback([] { run_demo(a); });
  }
  {
    static PerceptionSweepArgs a;
    auto* c = app.add_subcommand(
        "perception-sweep",
        "How precisely must a policy see: the scripted expert's success with its block and pad positions "
        "off by each given error");
    c->add_option("--out", a.out, "write sweep.csv, sweep.png and config.json here")->required();
    c->add_option("--tasks", a.tasks, "comma-separated tasks")->capture_default_str();
    c->add_option("--errors", a.errors, "comma-separated perception errors, mm")->capture_default_str();
    c->add_option("--colours", a.colours, "mono or poly")->capture_default_str();
    c->add_option("--trials", a.trials, "scenes per point")->capture_default_str()->check(CLI::PositiveNumber);
    c->add_option("--seed", a.seed, "scene, simulator and error seed")->capture_default_str();
    c->add_option("--side-gap", a.side_gap_mm, "aim P4's side-by-side slots this far apart (mm; clap eval --side-gap)")
        ->capture_default_str();
    c->add_option("--side-approach", a.side_approach_mm,
                  "bring P4's second first-layer block down this far outside its slot (mm; clap eval --side-approach)")
        ->capture_default_str();
    c->callback([] { run_perception_sweep(a); });
  }
  {
    static AimProbeArgs a;
    auto* c = app.add_subcommand(
        "aim-probe",
        "Does the policy aim the press at the block (the set-down at the slot) or below the cup: its planned press "
        "(let-go) from the expert's hover, and with the cup, the block or the slot moved sideways");
    c->add_option("--checkpoint", a.checkpoint, "checkpoint file or training output folder");
    c->add_flag("--expert", a.expert, "probe the scripted expert instead (it aims: follow 0 moving the cup, 1 moving the block)");
    c->add_option("--task", a.task, "P1, P2 or P4")->capture_default_str();
    c->add_option("--colours", a.colours, "mono or poly")->capture_default_str();
    c->add_option("--scenes", a.scenes, "evaluation scenes from --seed")->capture_default_str()->check(CLI::PositiveNumber);
    c->add_option("--seed", a.seed, "scene and flow-noise seed")->capture_default_str();
    c->add_option("--lead", a.lead, "frames before the expert's first press (set-down: its let-go) to take its hover at")
        ->capture_default_str()->check(CLI::Range(1, 90));
    c->add_option("--set-down", a.set_down,
                  "with --phase set-down: which of the expert's let-gos of a carried block to probe (1 = its first, "
                  "onto the pad; 2 on P2 = the top block onto the bottom one)")
        ->capture_default_str()->check(CLI::Range(1, 4));
    c->add_option("--offset", a.offset_mm, "how far the hover (or the block) is moved sideways, mm")
        ->capture_default_str();
    c->add_option("--move", a.move,
                  "what is moved: cup (the arm beside its hover; follow 1 = presses below itself), block (the "
                  "pressed block beside the cup, arm unmoved; follow 1 = sees it and aims) or, for the set-down, "
                  "slot (the pad, or the block the slot rests on, carry unmoved; follow 1 = sees it and aims) or "
                  "structure (the pad and the block the slot rests on, together)")
        ->capture_default_str()
        ->check(CLI::IsMember({"cup", "block", "slot", "structure"}));
    c->add_option("--phase", a.phase,
                  "what is probed: press (the empty cup onto a block) or set-down (the carried block onto its "
                  "slot, from the expert's carry --lead frames before it lets go; follow 1 = sets down below itself)")
        ->capture_default_str()
        ->check(CLI::IsMember({"press", "set-down"}));
    c->add_option("--closed-loop", a.closed_loop_s,
                  "with --phase set-down: run the policy through the chunk executor for up to this many seconds "
                  "and take where it lets go, instead of where its first chunk plans to (0, the default)")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
    c->add_option("--release-steps", a.release_steps,
                  "with --closed-loop: a chunk that plans a release past its executed steps, within this many, runs "
                  "through the release before re-inferring (clap eval --release-steps; 0: off)")
        ->capture_default_str();
    c->add_option("--threads", a.threads, "torch threads")->capture_default_str();
    c->add_option("--out", a.out, "write samples.jsonl, summary.json and config.json here");
    c->callback([] { run_aim_probe(a); });
  }
  {
    static std::vector<std::string> runs;
    auto* c = app.add_subcommand(
        "compare",
        "Compare evaluation runs (clap eval --out folders): success, failure classes, where the presses and "
        "set-downs landed, the goal slots filled, and the Fisher exact test of each later run against the first");
    c->add_option("runs", runs, "NAME=DIR[,DIR...] or DIR: a run's trials, pooled from every trials.jsonl under "
                                "its folders")
        ->required();
    c->callback([] { run_compare(runs); });
  }
  {
    static DaggerArgs a;
    auto* c = app.add_subcommand(
        "dagger",
        "Rounds of takeover patches (DAgger): the lead checkpoint drives, the scripted expert takes over at its "
        "presses and set-downs, the lead is fine-tuned on them, probed at the set-down and evaluated; the result "
        "leads the next round");
    c->add_option("--lead", a.lead, "round 1's lead: checkpoint file or training folder")->required();
    c->add_option("--base-data", a.base_data, "the corpus every round trains on besides the takeovers")->required();
    c->add_option("--out", a.out, "write round-N/, report.md, report.json and config.json here")->required();
    c->add_option("--preset", a.preset, "smoke (a minute) or round (the measured recipe: hours)")->capture_default_str();
    c->add_option("--rounds", a.rounds, "rounds, each led by the one before")->capture_default_str()->check(CLI::PositiveNumber);
    c->add_option("--validation", a.validation, "held-out episodes the trainings report their loss on");
    c->add_option("--tasks", a.tasks, "comma-separated tasks (default: the preset's)");
    c->add_option("--pick-takeovers", a.pick_takeovers, "pick takeovers a task and round (default: the preset's)");
    c->add_option("--place-takeovers", a.place_takeovers, "placement takeovers a task and round (default: the preset's)");
    c->add_option("--steps", a.steps, "training steps a round (default: the preset's)");
    c->add_option("--lr", a.lr, "the trainings' cosine peak (default: the preset's)")->check(CLI::PositiveNumber);
    c->add_flag("--bf16", a.bf16, "train with bf16 autocast where the CPU has it (the preset trains in fp32)");
    c->add_option("--lead-executed-steps", a.lead_executed_steps,
                  "steps of each of the lead's chunks run before it re-infers (default: the preset's)")
        ->check(CLI::Range(1, 50));
    c->add_option("--lead-release-steps", a.lead_release_steps,
                  "the lead's chunks run through a release planned this far ahead; 0: off (default: the preset's)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--takeover-links", a.takeover_links,
                  "links to each takeover episode in the training folder (default: the preset's)")
        ->check(CLI::PositiveNumber);
    c->add_option("--trials", a.trials, "closed-loop trials a task and seed (default: the preset's)");
    c->add_option("--seed", a.seed, "root seed of every collection, training and flow-noise draw")->capture_default_str();
    c->add_option("--threads", a.threads, "torch threads of the trainings, and collections, probes and trial settings run side by side")->capture_default_str()->check(CLI::PositiveNumber);
    c->add_flag("--force", a.force, "re-run stages that are already done");
    c->callback([] { run_dagger_rounds(a); });
  }
  {
    static ReproduceArgs a;
    auto* c = app.add_subcommand("reproduce", "Run the paper's study in simulation: collect, train, evaluate, report");
    c->add_option("--preset", a.preset, "smoke, quick or paper")->capture_default_str();
    c->add_option("--out", a.out, "study folder (default out/reproduce-<preset>)");
    c->add_option("--only", a.only, "run one stage (e.g. collect, train-full-multi, report)");
    c->add_flag("--force", a.force, "re-run stages that are already done");
    c->add_option("--seed", a.seed, "root seed")->capture_default_str();
    c->add_option("--threads", a.threads, "torch threads")->capture_default_str();
    c->callback([] { run_reproduce(a); });
  }
});
