// `clap collect`: demonstrations in simulation (Sec. III-D) with the
// human-like operator over the scripted expert. One kind of recording per
// call (--direction, or --patches), or a whole corpus (--preset).
#if defined(CLAP_HAVE_COLLECT)

#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "clap/collect/acquisition.h"
#include "clap/common/files.h"
#include "clap/common/stop_request.h"
#include "clap/data/analysis.h"
#include "clap/data/manifest.h"
#include "clap/policy/native_policy.h"
#include "clap/sim/camera_geometry.h"
#include "command_registry.h"

namespace clap::cli {
namespace {
namespace fs = std::filesystem;
using namespace clap::collect;

struct CollectArgs {
  std::string task = "P1";
  std::string direction = "reverse";
  std::string colours = "mono";
  std::string preset;
  bool patches = false;
  int episodes = 1;
  PatchCounts patches_counts{16, 48, 0, 0, 0, 0, 0};
  std::vector<double> correction_offsets_mm{1e3 * clap::collect::kCorrectionOffsetMinM,
                                            1e3 * clap::collect::kCorrectionOffsetMaxM};
  double correction_dwell_s = 0.0;
  std::vector<double> support_offsets_mm{0.0, 0.0};
  fs::path lead_policy;
  double lead_max_s = clap::collect::kTakeoverLeadDefaultS;
  int handover_window = clap::collect::kHandoverWindowDefaultSteps;
  int takeover_block = 1;
  bool expert_builds_before = false;
  int lead_executed_steps = clap::policy::kExecutedSteps;
  int lead_release_steps = 0;
  int threads = 1;
  int image_px = 96;
  double fovea_zoom = 0.0;
  double max_seconds = 0.0;
  double side_approach_mm = 0.0;
  std::uint64_t seed = 0;
  fs::path out;
};

// What one call records. A preset's corpus is described by the preset's own
// counts; the single-recording options do not apply to it and are left out.
nlohmann::json to_json(const CollectArgs& a) {
  nlohmann::json j{{"seed", a.seed}, {"max_seconds", a.max_seconds}, {"software_version", CLAP_VERSION}};
  if (a.fovea_zoom > 0) j["fovea_zoom"] = a.fovea_zoom;
  if (!a.preset.empty()) {
    const CorpusPreset p = corpus_preset(a.preset);
    std::vector<std::string> tasks;
    for (sim::Task t : p.tasks) tasks.emplace_back(sim::to_string(t));
    j["preset"] = p.name;
    j["image_px"] = p.image_px;
    j["corpus"] = {{"tasks", tasks},
                   {"reverse_per_task", p.reverse_per_task},
                   {"picks_per_task", p.picks_per_task},
                   {"placements_per_task", p.placements_per_task},
                   {"recoveries_per_task", p.recoveries_per_task},
                   {"forward_p2", p.forward_p2}};
    return j;
  }
  j["task"] = a.task;
  j["colours"] = a.colours;
  j["image_px"] = a.image_px;
  if (a.patches) {
    const PatchCounts& n = a.patches_counts;
    j["patches"] = {{"picks", n.picks}, {"placements", n.placements}, {"recoveries", n.recoveries},
                    {"corrections", n.corrections}, {"place_corrections", n.place_corrections},
                    {"takeovers", n.takeovers}, {"place_takeovers", n.place_takeovers}};
    if (n.corrections > 0 || n.place_corrections > 0) j["correction_offsets_mm"] = a.correction_offsets_mm;
    if (n.corrections > 0) j["correction_dwell_s"] = a.correction_dwell_s;
    if (n.place_corrections > 0) j["support_offsets_mm"] = a.support_offsets_mm;
    if (n.takeovers > 0 || n.place_takeovers > 0)
      j["takeover"] = {{"lead_policy", a.lead_policy.string()},
                       {"lead_max_s", a.lead_max_s},
                       {"handover_window_steps", a.handover_window},
                       {"takeover_block", a.takeover_block},
                       {"expert_builds_before", a.expert_builds_before},
                       {"lead_executed_steps", a.lead_executed_steps},
                       {"lead_release_steps", a.lead_release_steps},
                       {"lead_target_smoothing_s", RecordOptions{}.lead_executor.target_smoothing_s}};
  } else {
    j["direction"] = a.direction;
    j["episodes"] = a.episodes;
  }
  return j;
}

// The expert's timings shape what a policy can learn (release_s: the dwell
// before a reversed suck edge), so a corpus records the ones it was made with.
nlohmann::json expert_json(const tasks::ExpertConfig& e) {
  return {{"speed_m_s", e.speed_m_s},           {"min_segment_s", e.min_segment_s},
          {"press_depth_m", e.press_depth_m},   {"wait_seal_s", e.wait_seal_s},
          {"release_s", e.release_s},           {"max_grasp_attempts", e.max_grasp_attempts},
          {"detour_clearance_m", e.detour_clearance_m},
          {"disassembly_turns_at_pick", e.disassembly_turns_at_pick},
          {"side_approach_m", e.side_approach_m}};
}

nlohmann::json operator_json(const OperatorConfig& o) {
  return {{"tremor_rad", o.tremor_rad},         {"tremor_hz", o.tremor_hz},
          {"latency_ticks", o.latency_ticks},   {"hunt_median_s", o.hunt_median_s},
          {"hunt_log_sigma", o.hunt_log_sigma}, {"hunt_error_m", o.hunt_error_m},
          {"hunt_shrink", o.hunt_shrink},       {"hunt_height_m", o.hunt_height_m},
          {"residual_error_m", o.residual_error_m}};
}

sim::Task parse_task(const std::string& s) {
  try {
    return sim::task_from_string(s);
  } catch (const std::exception&) {
    throw CommandError("unknown task '" + s + "' (P1, P2, P4)");
  }
}
sim::Colours parse_colours(const std::string& s) {
  try {
    return sim::colours_from_string(s);
  } catch (const std::exception&) {
    throw CommandError("unknown colour setting '" + s + "' (mono, poly)");
  }
}

void report(const char* what, const CollectSummary& s) { std::fputs(describe(what, s).c_str(), stdout); }

void finish_dir(const fs::path& dir) {
  data::write_manifest(dir, data::build_manifest(dir));
}

// After a stop request (Ctrl-C, SIGTERM) the collection ends early but whole:
// the report and the manifest cover what was written, and the exit status says
// the count was not reached.
void fail_if_stopped(const CollectSummary& s, const fs::path& out) {
  if (!s.stopped) return;
  std::fflush(stdout);  // the report first, then main's message on stderr
  throw CommandError("stopped on request after " + std::to_string(s.written) + " episode(s); those in " +
                       out.string() + " are whole and in its manifest.json");
}

void run_preset(const CollectArgs& a, RecordOptions base) {
  CorpusPreset p;
  try {
    p = corpus_preset(a.preset);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  base.image_px = p.image_px;
  const fs::path train = a.out / "train";
  const fs::path forward = a.out / "forward_P2";
  CollectSummary all;
  auto add = [&](const CollectSummary& s) {
    all.written += s.written;
    all.failed_attempts += s.failed_attempts;
    all.gave_up += s.gave_up;
    all.sim_seconds += s.sim_seconds;
    all.wall_seconds += s.wall_seconds;
    all.frames += s.frames;
    all.stopped = all.stopped || s.stopped;
  };
  // A stage stopped on request: the training corpus so far gets its manifest.
  auto stop_if_asked = [&](const CollectSummary& s) {
    if (!s.stopped) return;
    finish_dir(train);
    fail_if_stopped(all, train);
  };
  for (sim::Task task : p.tasks) {
    // Full trajectories, always reversed (Sec. III-D), half in each colour setting.
    for (sim::Colours colours : {sim::Colours::kMono, sim::Colours::kPoly}) {
      CollectOptions c;
      c.record = base;
      c.record.kind = Recording::kReverseFull;
      c.record.task = task;
      c.record.colours = colours;
      c.record.seed = derive_seed(a.seed, std::string("reverse/") + sim::to_string(task) + "/" + sim::to_string(colours));
      c.episodes = colours == sim::Colours::kMono ? (p.reverse_per_task + 1) / 2 : p.reverse_per_task / 2;
      c.name_prefix = std::string(sim::to_string(task)) + "_reverse_" + sim::to_string(colours);
      if (c.episodes == 0) continue;
      const CollectSummary s = clap::collect::collect(c, directory_sink(train));
      add(s);
      report((std::string(sim::to_string(task)) + " reverse " + sim::to_string(colours)).c_str(), s);
      stop_if_asked(s);
    }
    PatchCounts counts;
    counts.picks = p.picks_per_task;
    counts.placements = p.placements_per_task;
    counts.recoveries = p.recoveries_per_task;
    const CollectSummary s = collect_patches(task, sim::Colours::kPoly, counts,
                                             derive_seed(a.seed, std::string("patches/") + sim::to_string(task)),
                                             base, directory_sink(train), true);
    add(s);
    report((std::string(sim::to_string(task)) + " patches").c_str(), s);
    stop_if_asked(s);
  }
  finish_dir(train);
  if (p.forward_p2 > 0) {
    CollectOptions c;
    c.record = base;
    c.record.kind = Recording::kForwardFull;
    c.record.task = sim::Task::kP2;
    c.record.seed = derive_seed(a.seed, "forward/P2");
    c.episodes = p.forward_p2;
    c.name_prefix = "P2_forward";
    const CollectSummary s = clap::collect::collect(c, directory_sink(forward));
    add(s);
    report("P2 forward (dwell)", s);
    finish_dir(forward);
    fail_if_stopped(all, forward);
  }
  report("total", all);
  std::printf("training corpus: %s (manifest.json; raw disassemblies in raw/)\n", train.c_str());
  if (p.forward_p2 > 0) {
    std::printf("compare dwell:   clap data dwell %s %s --out %s\n", forward.c_str(), train.c_str(),
                (a.out / "dwell.png").c_str());
  }
}

// The lead policy of takeover patches, refused up front when the recording
// cannot show it what it reads (image size, fovea).
std::unique_ptr<clap::policy::NativePolicy> load_lead_policy(const CollectArgs& a) {
  const fs::path file = clap::policy::checkpoint_file(a.lead_policy);
  try {
    const clap::policy::CheckpointSummary summary = clap::policy::read_checkpoint_summary(file);
    if (summary.model.image_size != a.image_px)
      throw CommandError("--lead-policy reads " + std::to_string(summary.model.image_size) + " px images; give --image-px " +
                         std::to_string(summary.model.image_size));
    if (summary.train.fovea_zoom > 0 && summary.train.fovea_zoom != a.fovea_zoom)
      throw CommandError("--lead-policy reads the fovea at zoom " + std::to_string(summary.train.fovea_zoom) +
                         "; give the same --fovea-zoom");
    clap::policy::NativePolicy::Options options;
    options.threads = a.threads;
    options.seed = a.seed;
    return clap::policy::NativePolicy::load(file, options);
  } catch (const clap::policy::CheckpointError& e) {
    throw CommandError(std::string("--lead-policy: ") + e.what());
  }
}

void add_collect(CLI::App& app) {
  auto* cmd = app.add_subcommand("collect", "Record demonstrations in simulation (Sec. III-D)");
  static CollectArgs a;
  cmd->add_option("--task", a.task, "P1, P2 or P4");
  cmd->add_option("--direction", a.direction, "forward (assemble) or reverse (disassemble, then eq. 8)");
  cmd->add_option("--episodes", a.episodes, "number of demonstrations")->check(CLI::NonNegativeNumber);
  cmd->add_option("--colours", a.colours, "mono or poly");
  cmd->add_option("--out", a.out, "output folder")->required();
  cmd->add_option("--seed", a.seed, "root seed");
  cmd->add_flag("--patches", a.patches, "record the task's phase patches instead (picks forward, placements reversed)");
  cmd->add_option("--picks", a.patches_counts.picks, "pick patches (with --patches)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--placements", a.patches_counts.placements, "placement patches (with --patches)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--recoveries", a.patches_counts.recoveries,
                  "recovery patches (with --patches): a missed press, then lift, re-press, seal")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--corrections", a.patches_counts.corrections,
                  "correction patches (with --patches): the approach ends off (--correction-offsets), the "
                  "descent moves back over the press point, seal, lift")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--correction-offsets", a.correction_offsets_mm,
                  "MIN,MAX: how far off, in mm, the correction patches' approach and the placement corrections' "
                  "hover end, drawn uniformly per take")
      ->expected(2)
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--correction-dwell", a.correction_dwell_s,
                  "seconds the correction patches' cup rests at its off hover before the descent moves it back "
                  "(0 = at once)")
      ->check(CLI::Range(0.0, clap::collect::kMaxCorrectionDwellS))
      ->capture_default_str();
  cmd->add_option("--place-corrections", a.patches_counts.place_corrections,
                  "placement correction patches (with --patches): the hover over the slot ends off "
                  "(--correction-offsets), "
                  "the block is moved back over the set-down point, set down, released")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--support-offsets", a.support_offsets_mm,
                  "MIN,MAX: placement corrections onto a block (P2, P4) only, with each block set on the pad "
                  "before it standing this far off its slot, in mm, drawn per block; the corrected set-down aims "
                  "at the block beneath as it stands (0,0 = off: any placement, the blocks before on their slots)")
      ->expected(2)
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--takeovers", a.patches_counts.takeovers,
                  "takeover patches (with --patches; DAgger): --lead-policy drives until it is about to suck, "
                  "the expert takes over from there and presses, seals, lifts; only the expert's part is kept")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--place-takeovers", a.patches_counts.place_takeovers,
                  "placement takeover patches (with --patches; DAgger): --lead-policy picks and carries until it "
                  "is about to let go, the expert takes over holding the block and sets it down on its slot")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--lead-policy", a.lead_policy, "checkpoint (file or training folder) that drives before a takeover");
  cmd->add_option("--lead-seconds", a.lead_max_s,
                  "the longest the lead policy drives a block (--takeover-block); at the first block the expert then "
                  "takes over wherever the arm is")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--takeover-block", a.takeover_block,
                  "the task's block the takeovers hand over at (1 = the first): the lead policy builds the blocks "
                  "before it, the expert goes on from the structure as it stands; 0 = drawn per take")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_flag("--expert-builds-before", a.expert_builds_before,
               "at a later --takeover-block: the scripted expert builds the blocks before it and the lead policy "
               "drives that block alone (--lead-seconds); most takes led from the start fail with the lead "
               "building too little");
  cmd->add_option("--lead-executed-steps", a.lead_executed_steps,
                  "steps of each of the lead policy's chunks run before it re-infers (clap eval --executed-steps)")
      ->check(CLI::Range(1, clap::policy::kChunkSize))
      ->capture_default_str();
  cmd->add_option("--lead-release-steps", a.lead_release_steps,
                  "the lead's chunks run through a release planned this far ahead (clap eval --release-steps; 0: off)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--handover-window", a.handover_window,
                  "control steps before the lead policy's first suck (--takeovers) or its release of a held block "
                  "(--place-takeovers) that the handover is drawn from")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--threads", a.threads, "torch threads of the lead policy")->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--preset", a.preset, "a whole corpus: smoke, quick or paper");
  cmd->add_option("--image-px", a.image_px, "camera image size (both cameras), 0 = none")->check(CLI::NonNegativeNumber);
  cmd->add_option("--fovea-zoom", a.fovea_zoom,
                  "also record the head camera's window around the cup (\"fovea\") at this zoom, 1-16; 0 = none")
      ->check(CLI::Range(0.0, clap::sim::kMaxFoveaZoom));
  cmd->add_option("--max-seconds", a.max_seconds, "time budget of one demonstration (0 = by block count)");
  cmd->add_option("--side-approach", a.side_approach_mm,
                  "a block whose P4 first-layer slot has a block beside it comes down this far (mm) outside it and "
                  "moves in at the hover; a disassembly leaves it that way, so reversed it approaches so too "
                  "(clap eval --expert --side-approach)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->callback([] {
    RecordOptions base;
    base.image_px = a.image_px;
    base.fovea_zoom = a.fovea_zoom;
    base.max_seconds = a.max_seconds;
    base.expert.side_approach_m = 1e-3 * a.side_approach_mm;
    base.correction_offset_min_m = 1e-3 * a.correction_offsets_mm.at(0);
    base.correction_offset_max_m = 1e-3 * a.correction_offsets_mm.at(1);
    base.correction_dwell_s = a.correction_dwell_s;
    base.support_offset_min_m = 1e-3 * a.support_offsets_mm.at(0);
    base.support_offset_max_m = 1e-3 * a.support_offsets_mm.at(1);
    if (!(base.support_offset_min_m >= 0 && base.support_offset_min_m <= base.support_offset_max_m))
      throw CommandError("--support-offsets: need 0 <= MIN <= MAX (mm)");
    if (base.support_offset_max_m > 0 && !(a.patches && a.patches_counts.place_corrections > 0))
      throw CommandError("--support-offsets shapes placement corrections only: give --patches --place-corrections N");
    if (base.support_offset_max_m > 0 && a.preset.empty() && parse_task(a.task) == sim::Task::kP1)
      throw CommandError("--support-offsets: P1 sets no block on another; give --task P2 or P4");
    if (!(base.correction_offset_min_m > 0 && base.correction_offset_min_m <= base.correction_offset_max_m))
      throw CommandError("--correction-offsets: need 0 < MIN <= MAX (mm)");
    std::unique_ptr<clap::policy::NativePolicy> lead;
    if (a.patches && (a.patches_counts.takeovers > 0 || a.patches_counts.place_takeovers > 0)) {
      if (a.lead_policy.empty()) throw CommandError("--takeovers and --place-takeovers need --lead-policy CKPT");
      lead = load_lead_policy(a);
      base.lead_policy = lead.get();
      base.lead_max_s = a.lead_max_s;
      base.handover_window_steps = a.handover_window;
      base.takeover_block = a.takeover_block;
      base.expert_builds_before = a.expert_builds_before;
      if (a.lead_release_steps != 0 &&
          (a.lead_release_steps <= a.lead_executed_steps || a.lead_release_steps > clap::policy::kChunkSize))
        throw CommandError("--lead-release-steps must be 0 (off) or in (--lead-executed-steps, " +
                           std::to_string(clap::policy::kChunkSize) + "]");
      base.lead_executor.executed_steps = a.lead_executed_steps;
      base.lead_executor.release_steps = a.lead_release_steps;
    } else if (!a.lead_policy.empty()) {
      throw CommandError("--lead-policy drives takeover patches only: give --patches --takeovers N or --place-takeovers N");
    }
    // Validate names before anything touches the disk.
    if (!a.preset.empty()) {
      try {
        corpus_preset(a.preset);
      } catch (const std::invalid_argument& e) {
        throw CommandError(e.what());
      }
    } else {
      parse_task(a.task);
      parse_colours(a.colours);
    }
    if (fs::exists(a.out) && !fs::is_directory(a.out)) throw CommandError(a.out.string() + " is not a directory");
    fs::create_directories(a.out);
    nlohmann::json cfg = to_json(a);
    cfg["operator"] = operator_json(base.op);
    cfg["expert"] = expert_json(base.expert);
    cfg["off_centre_m"] = base.off_centre_m;
    write_text_atomically(a.out / "collect_config.json", cfg.dump(2) + "\n");
    stop_on_signals();
    if (!a.preset.empty()) {
      run_preset(a, base);
      return;
    }
    const sim::Task task = parse_task(a.task);
    const sim::Colours colours = parse_colours(a.colours);
    if (a.patches) {
      const CollectSummary s = collect_patches(task, colours, a.patches_counts, a.seed, base, directory_sink(a.out));
      finish_dir(a.out);
      report("patches", s);
      fail_if_stopped(s, a.out);
      return;
    }
    if (a.direction != "forward" && a.direction != "reverse")
      throw CommandError("unknown direction '" + a.direction + "' (forward, reverse)");
    CollectOptions c;
    c.record = base;
    c.record.kind = a.direction == "forward" ? Recording::kForwardFull : Recording::kReverseFull;
    c.record.task = task;
    c.record.colours = colours;
    c.record.seed = a.seed;
    c.episodes = a.episodes;
    c.name_prefix = a.task + "_" + a.direction;
    const CollectSummary s = clap::collect::collect(c, directory_sink(a.out));
    finish_dir(a.out);
    report(a.direction.c_str(), s);
    fail_if_stopped(s, a.out);
    if (s.written < a.episodes)
      throw CommandError(std::to_string(a.episodes - s.written) + " demonstration(s) could not be completed");
  });
}

}  // namespace
}  // namespace clap::cli

CLAP_REGISTER_COMMANDS(collect, [](CLI::App& app) { clap::cli::add_collect(app); });

#endif  // CLAP_HAVE_COLLECT
