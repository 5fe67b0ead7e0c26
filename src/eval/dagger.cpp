#include "clap/eval/dagger.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "clap/collect/acquisition.h"
#include "clap/common/files.h"
#include "clap/common/names.h"
#include "clap/common/parallel.h"
#include "clap/common/rng.h"
#include "clap/data/analysis.h"
#include "clap/data/manifest.h"
#include "clap/data/mixture.h"
#include "clap/eval/aim_probe.h"
#include "clap/eval/evaluate.h"
#include "clap/eval/study.h"
#include "clap/policy/native_policy.h"

namespace clap::eval {

namespace fs = std::filesystem;

DaggerPreset dagger_preset(const std::string& name) {
  DaggerPreset p;
  p.name = name;
  if (name == "smoke") {
    // Every stage once, in about a minute: the test of the pipeline, not of learning.
    p.tasks = {"P1"};
    p.pick_takeovers = 1;
    p.place_takeovers = 1;
    p.lead_seconds = 6.0;
    p.train_preset = "smoke";
    p.steps = 4;
    p.probe_scenes = 1;
    p.trials = 1;
    p.eval_seeds = {0};
    p.budget_scale = 0.3;
  } else if (name == "round") {
    // Run DD's round with pick takeovers mixed in (docs/results.md, "Run DD":
    // 150 placement takes cost 11-25 min of one core a task, pick takes come
    // at 9-10 a minute; 4,000 steps took 19-22 min at 2 threads).
    p.pick_takeovers = 100;
    p.place_takeovers = 150;
  } else {
    throw std::invalid_argument("unknown dagger preset '" + name + "' (did you mean '" +
                                closest_name(name, {"smoke", "round"}) + "'? presets: smoke, round)");
  }
  return p;
}

nlohmann::json to_json(const DaggerPreset& p) {
  return {{"name", p.name},
          {"tasks", p.tasks},
          {"pick_takeovers", p.pick_takeovers},
          {"place_takeovers", p.place_takeovers},
          {"lead_seconds", p.lead_seconds},
          {"lead_executed_steps", p.lead_executed_steps},
          {"lead_release_steps", p.lead_release_steps},
          {"expert_builds_before", p.expert_builds_before},
          {"takeover_links", p.takeover_links},
          {"train_preset", p.train_preset},
          {"steps", p.steps},
          {"lr", p.lr},
          {"fp32", p.fp32},
          {"probe_scenes", p.probe_scenes},
          {"probe_lead", p.probe_lead},
          {"probe_offset_mm", p.probe_offset_mm},
          {"trials", p.trials},
          {"eval_seeds", p.eval_seeds},
          {"budget_scale", p.budget_scale}};
}

namespace {

void say(const std::string& line) {
  std::fprintf(stderr, "[dagger] %s\n", line.c_str());
  std::fflush(stderr);
}

fs::path round_dir(const DaggerOptions& o, int round) {
  return o.out_dir / ("round-" + std::to_string(round));
}

fs::path takeover_dir(const fs::path& round, const std::string& task, const char* kind) {
  return round / "takeovers" / (task + "-" + kind);
}

const double kNaN = std::numeric_limits<double>::quiet_NaN();

double json_number_or_nan(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : kNaN;
}

int episode_count(const fs::path& dir) {
  return fs::is_directory(dir) ? static_cast<int>(data::episodes_under(dir).size()) : 0;
}

// The lead's takeovers of one kind on one task.
void collect_takeovers(const DaggerOptions& o, const fs::path& lead_ckpt, const std::string& task_name,
                       bool place, std::uint64_t seed, const fs::path& out) {
  const DaggerPreset& p = o.preset;
  const policy::CheckpointSummary summary = policy::read_checkpoint_summary(lead_ckpt);
  policy::NativePolicy::Options lead_options;
  lead_options.threads = 1;
  lead_options.seed = seed;
  const auto lead = policy::NativePolicy::load(lead_ckpt, lead_options);
  collect::RecordOptions base;
  base.image_px = summary.model.image_size;
  base.fovea_zoom = summary.train.fovea_zoom;
  base.lead_policy = lead.get();
  base.lead_max_s = p.lead_seconds;
  base.lead_executor.executed_steps = p.lead_executed_steps;
  base.lead_executor.release_steps = p.lead_release_steps;
  const sim::Task task = sim::task_from_string(task_name);
  collect::PatchCounts counts;
  if (place) {
    counts.place_takeovers = p.place_takeovers;
    if (task != sim::Task::kP1 && p.expert_builds_before) {
      base.takeover_block = 0;
      base.expert_builds_before = true;
    }
  } else {
    counts.takeovers = p.pick_takeovers;
  }
  fs::remove_all(out);
  fs::create_directories(out);
  const collect::CollectSummary s =
      collect::collect_patches(task, sim::Colours::kMono, counts, seed, base, collect::directory_sink(out));
  data::write_manifest(out, data::build_manifest(out));
  const std::string described = describe(place ? "place-takeovers" : "takeovers", s);
  write_text_atomically(out / "collect_report.txt", described);
  say(out.string() + ":\n" + described);
  if (s.stopped) throw std::runtime_error("stopped on request while collecting " + out.string());
}

// The set-down probe, moving `move` (the cup or the slot): OUT/samples.jsonl and OUT/summary.json.
void probe_set_down(const DaggerOptions& o, const fs::path& ckpt, const std::string& task_name, AimMove move,
                    const fs::path& out) {
  const DaggerPreset& p = o.preset;
  PolicySource source;
  source.checkpoint = ckpt;
  source.threads = 1;
  source.seed = o.seed;
  PolicyFactory factory(source);
  AimProbeSpec spec;
  spec.phase = AimPhase::kSetDown;
  spec.move = move;
  spec.task = sim::task_from_string(task_name);
  spec.scenes = p.probe_scenes;
  spec.seed = o.seed;
  spec.lead = p.probe_lead;
  spec.offset_m = 1e-3 * p.probe_offset_mm;
  spec.sim.image_width = spec.sim.image_height = factory.native()->summary().model.image_size;
  spec.sim.fovea_zoom = factory.fovea_zoom();
  const PolicyProvider provider = [&](const sim::SimRobot& robot) -> policy::Policy& {
    return factory.for_robot(robot);
  };
  const AimProbeResult r = probe_aim(provider, spec);
  fs::create_directories(out);
  std::ostringstream jsonl;
  for (const auto& s : r.samples)
    jsonl << nlohmann::json{{"scene", s.scene},
                            {"move_mm", {1e3 * s.offset.x, 1e3 * s.offset.y}},
                            {"planned_let_go", s.planned_press},
                            {"let_go_step", s.press_step},
                            {"let_go_mm", {1e3 * s.press.x, 1e3 * s.press.y, 1e3 * s.press.z}}}
                 .dump()
          << "\n";
  write_text_atomically(out / "samples.jsonl", jsonl.str());
  const auto mm = [](std::vector<double> v) {
    for (double& x : v) x *= 1e3;
    return data::quartiles(std::move(v));
  };
  const data::Quartiles follow = data::quartiles(r.follow());
  const data::Quartiles unmoved = mm(r.press_lateral(false)), moved = mm(r.press_lateral(true));
  const auto or_null = [](const data::Quartiles& q, double v) -> nlohmann::json {
    if (q.count == 0) return nullptr;
    return v;
  };
  const nlohmann::json summary = {
      {"checkpoint", ckpt.string()},
      {"task", task_name},
      {"move", to_string(move)},
      {"scenes", p.probe_scenes},
      {"lead", p.probe_lead},
      {"offset_mm", p.probe_offset_mm},
      {"follow_median", or_null(follow, follow.median)},
      {"follow_q25", or_null(follow, follow.q25)},
      {"follow_q75", or_null(follow, follow.q75)},
      {"follow_moves", follow.count},
      {"let_go_from_slot_unmoved_mm_median", or_null(unmoved, unmoved.median)},
      {"let_go_from_slot_moved_mm_median", or_null(moved, moved.median)},
      {"scenes_without_let_go", r.scenes_without_press},
      {"unreachable", r.unreachable}};
  write_text_atomically(out / "summary.json", summary.dump(2) + "\n");
}

// Closed-loop trials: OUT/trials.jsonl, OUT/summary.json, OUT/config.json.
void evaluate_round(const DaggerOptions& o, const fs::path& ckpt, const std::string& task_name,
                    std::uint64_t seed, const fs::path& out) {
  const DaggerPreset& p = o.preset;
  fs::remove_all(out);
  PolicySource source;
  source.checkpoint = ckpt;
  source.threads = 1;
  source.seed = seed;
  SettingSpec setting;
  setting.task = sim::task_from_string(task_name);
  setting.trials = p.trials;
  setting.seed = seed;  // the scenes `clap eval --seed S` draws, so rounds compare with any eval
  setting.budget_scale = p.budget_scale;
  setting.image_size = policy::read_checkpoint_summary(ckpt).model.image_size;
  ArtefactOptions art;
  art.out_dir = out;
  art.trace_trials = 1;
  const SettingResult r = evaluate_setting(source, setting, art);
  nlohmann::json summary = summary_json(r);
  summary["task"] = task_name;
  summary["seed"] = seed;
  write_text_atomically(out / "summary.json", summary.dump(2) + "\n");
  write_text_atomically(out / "config.json",
                        nlohmann::json{{"checkpoint", ckpt.string()}, {"task", task_name}, {"colours", "mono"},
                                       {"trials", p.trials}, {"seed", seed}, {"budget_scale", p.budget_scale},
                                       {"image_size", setting.image_size}}
                                .dump(2) +
                            "\n");
}

// One round's figures, read back from disk so that a resumed run reports the same.
DaggerRound read_round(const DaggerOptions& o, int round, const fs::path& lead) {
  DaggerRound r;
  r.round = round;
  r.lead = lead;
  const fs::path dir = round_dir(o, round);
  r.model = dir / "model";
  for (const std::string& task : o.preset.tasks) {
    DaggerTaskResult t;
    t.takeovers = episode_count(takeover_dir(dir, task, "pick")) + episode_count(takeover_dir(dir, task, "place"));
    std::vector<double> set_down_medians;
    for (std::uint64_t seed : o.preset.eval_seeds) {
      const fs::path f = dir / "eval" / ("seed" + std::to_string(seed)) / task / "summary.json";
      if (!fs::exists(f)) continue;
      const nlohmann::json j = nlohmann::json::parse(read_text(f));
      t.successes += j.value("successes", 0);
      t.trials += j.value("trials", 0);
      t.slots_filled += j.value("slots_filled", 0);
      t.slots += j.value("slots", 0);
      if (j.contains("failures"))
        for (const auto& [cls, n] : j["failures"].items()) t.failures[cls.at(0)] += n.get<int>();
      const double sd = json_number_or_nan(j, "set_down_lateral_mm_median");
      if (!std::isnan(sd)) set_down_medians.push_back(sd);
    }
    t.set_down_lateral_mm_median = set_down_medians.empty() ? kNaN : data::quartiles(set_down_medians).median;
    const auto follow = [&](const char* folder) {
      const fs::path probe = dir / folder / task / "summary.json";
      return fs::exists(probe) ? json_number_or_nan(nlohmann::json::parse(read_text(probe)), "follow_median") : kNaN;
    };
    t.follow_median = follow("probe");
    t.slot_follow_median = follow("probe-slot");
    r.tasks[task] = t;
  }
  return r;
}

std::string fixed(double v, int decimals) {
  if (std::isnan(v)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string report_markdown(const DaggerOptions& o, const std::vector<DaggerRound>& rounds) {
  std::ostringstream md;
  md << "# Takeover rounds (DAgger)\n\n"
     << "Preset `" << o.preset.name << "`, root seed " << o.seed << ", round 1 led by `" << o.lead.string()
     << "`, base corpus `" << o.base_data.string() << "`. Each round: " << o.preset.pick_takeovers << " pick and "
     << o.preset.place_takeovers << " placement takeovers a task led by the round's lead, the lead fine-tuned ("
     << o.preset.steps << " steps) on the base corpus plus every round's takeovers so far (each counted "
     << o.preset.takeover_links << " times), the set-down probe with the cup moved (follow 1: the let-go copies the "
     << "cup; 0: it aims at the slot) and with the slot moved (1: it aims at the slot; 0: it does not look), " << o.preset.trials << " closed-loop trials a task and seed (seeds";
  for (auto s : o.preset.eval_seeds) md << " " << s;
  md << "). The configuration is in `config.json`.\n\n"
     << "| round | task | takeovers written | success | C / W / E / N / F | slots filled | set-down miss, median of "
        "all (mm) | "
        "set-down follow, cup / slot moved (median) |\n"
     << "|---|---|---|---|---|---|---|---|\n";
  for (const DaggerRound& r : rounds)
    for (const auto& [task, t] : r.tasks) {
      const auto n = [&](char c) {
        const auto it = t.failures.find(c);
        return it == t.failures.end() ? 0 : it->second;
      };
      md << "| " << r.round << " | " << task << " | " << t.takeovers << " | " << t.successes << "/" << t.trials
         << " | " << n('C') << " / " << n('W') << " / " << n('E') << " / " << n('N') << " / " << n('F') << " | "
         << t.slots_filled << "/" << t.slots << " | " << fixed(t.set_down_lateral_mm_median, 1) << " | "
         << fixed(t.follow_median, 2) << " / " << fixed(t.slot_follow_median, 2) << " |\n";
    }
  return md.str();
}

nlohmann::json report_json(const std::vector<DaggerRound>& rounds) {
  nlohmann::json j = nlohmann::json::array();
  for (const DaggerRound& r : rounds) {
    nlohmann::json tasks = nlohmann::json::object();
    for (const auto& [task, t] : r.tasks) {
      nlohmann::json failures = nlohmann::json::object();
      for (const auto& [c, n] : t.failures) failures[std::string(1, c)] = n;
      const auto num = [](double v) -> nlohmann::json {
        if (std::isnan(v)) return nullptr;
        return v;
      };
      tasks[task] = {{"takeovers", t.takeovers},
                     {"successes", t.successes},
                     {"trials", t.trials},
                     {"failures", failures},
                     {"slots_filled", t.slots_filled},
                     {"slots", t.slots},
                     {"set_down_lateral_mm_median", num(t.set_down_lateral_mm_median)},
                     {"set_down_follow_median", num(t.follow_median)},
                     {"set_down_slot_follow_median", num(t.slot_follow_median)}};
    }
    j.push_back({{"round", r.round}, {"lead", r.lead.string()}, {"model", r.model.string()}, {"tasks", tasks}});
  }
  return j;
}

}  // namespace

int link_training_data(const fs::path& base, const std::vector<fs::path>& takeovers, int links,
                       const fs::path& out) {
  // Checked here as well: with no takeover folder, link_mixture sees no source with `links`.
  if (links < 1) throw std::invalid_argument("takeover links must be >= 1");
  std::vector<data::MixSource> sources = {{base, 1, "base_", false}};
  // The set's index keeps two rounds' same-named takes apart.
  for (std::size_t i = 0; i < takeovers.size(); ++i)
    sources.push_back({takeovers[i], links, "takeover" + std::to_string(i) + "_", true});
  int made = 0;
  for (const data::MixCount& c : data::link_mixture(sources, {}, out)) made += c.links;
  return made;
}

DaggerReport run_dagger(const DaggerOptions& o) {
  const DaggerPreset& p = o.preset;
  if (o.rounds < 1) throw std::invalid_argument("rounds must be >= 1");
  const fs::path first_lead = policy::checkpoint_file(o.lead);
  if (!fs::exists(first_lead)) throw std::invalid_argument("lead: no checkpoint at '" + first_lead.string() + "'");
  if (!fs::is_directory(o.base_data))
    throw std::invalid_argument("base corpus '" + o.base_data.string() + "' is not a folder");
  for (const std::string& t : p.tasks) sim::task_from_string(t);  // a bad name fails before any work
  fs::create_directories(o.out_dir);
  nlohmann::json config = {{"preset", to_json(p)},       {"lead", o.lead.string()},
                           {"base_data", o.base_data.string()}, {"validation", o.validation.string()},
                           {"rounds", o.rounds},         {"seed", o.seed},
                           {"threads", o.threads}};
  write_text_atomically(o.out_dir / "config.json", config.dump(2) + "\n");
  StageLedger ledger(o.out_dir);
  DaggerReport report;
  auto run = [&](const std::string& stage, const nlohmann::json& stage_config, const std::function<void()>& body) {
    ledger.run(stage, stage_config, o.force, body, say);
  };
  // Collections, probes and trials are single-threaded and independent of
  // each other: `threads` of them run side by side.
  std::vector<std::function<void()>> side_by_side;
  const auto run_side_by_side = [&] {
    run_in_parallel(side_by_side, o.threads);
    side_by_side.clear();
  };

  fs::path lead = first_lead;
  std::vector<fs::path> takeover_sets;
  // What each training read: every round's takeover stages so far. A stage
  // re-run with another configuration makes every stage after it re-run too.
  nlohmann::json takeover_configs = nlohmann::json::array();
  for (int round = 1; round <= o.rounds; ++round) {
    const fs::path dir = round_dir(o, round);
    const std::string tag = "r" + std::to_string(round);
    const nlohmann::json lead_json = lead.string();
    for (const std::string& task : p.tasks)
      for (const bool place : {false, true}) {
        const int count = place ? p.place_takeovers : p.pick_takeovers;
        if (count == 0) continue;
        const char* kind = place ? "place" : "pick";
        const std::uint64_t seed = derive_seed(o.seed, "dagger-" + tag + "-" + kind + "-" + task);
        const nlohmann::json c = {{"lead", lead_json},
                                  {"kind", kind},
                                  {"takeovers", count},
                                  {"seed", seed},
                                  {"lead_seconds", p.lead_seconds},
                                  {"lead_executed_steps", p.lead_executed_steps},
                                  {"lead_release_steps", p.lead_release_steps},
                                  {"expert_builds_before", place && p.expert_builds_before}};
        const fs::path out = takeover_dir(dir, task, kind);
        side_by_side.push_back([&run, &o, &lead, tag, task, kind, place, seed, c, out] {
          run(tag + "-takeovers-" + task + "-" + kind, c, [&] { collect_takeovers(o, lead, task, place, seed, out); });
        });
        takeover_sets.push_back(out);
        takeover_configs.push_back(c);
      }
    // The last task's collections (P4's, the slowest) first, so that the last to finish is short.
    std::reverse(side_by_side.begin(), side_by_side.end());
    run_side_by_side();

    const fs::path model = dir / "model";
    const std::uint64_t train_seed = derive_seed(o.seed, "dagger-" + tag + "-train");
    const nlohmann::json train_config = {
        {"init_from", lead_json},        {"base_data", o.base_data.string()}, {"links", p.takeover_links},
        {"train_preset", p.train_preset}, {"steps", p.steps},                 {"lr", p.lr},
        {"fp32", p.fp32},                {"seed", train_seed},                {"validation", o.validation.string()},
        {"takeovers", takeover_configs}};
    run(tag + "-train", train_config, [&] {
      // Deterministic, so a resumed training reads the same links.
      const int linked = link_training_data(o.base_data, takeover_sets, p.takeover_links, dir / "data");
      say(tag + ": " + std::to_string(linked) + " training episodes linked under " + (dir / "data").string());
      policy::TrainOptions t;
      t.config = policy::train_preset(p.train_preset);
      t.config.steps = p.steps;
      t.config.decay_steps = std::max(p.steps, t.config.warmup);
      t.config.peak_lr = p.lr;
      t.config.end_lr = p.lr / 10;
      t.config.bf16 = !p.fp32;
      t.config.seed = train_seed;
      t.config.threads = o.threads;
      t.data_dir = dir / "data";
      t.validation_dir = o.validation;
      t.out_dir = model;
      t.init_from = lead;
      policy::validate(t.config);
      // A killed training resumes from its own checkpoint; one begun with
      // another configuration starts afresh.
      const fs::path marker = model / "stage_config.json";
      const bool same = !o.force && fs::exists(marker) && nlohmann::json::parse(read_text(marker)) == train_config;
      if (!same) {
        fs::remove_all(model);
        fs::create_directories(model);
        write_text_atomically(marker, train_config.dump(2) + "\n");
      }
      t.resume = same && fs::exists(policy::checkpoint_file(model));
      policy::train(t);
    });
    const fs::path model_ckpt = policy::checkpoint_file(model);

    for (const std::string& task : p.tasks)
      for (const AimMove move : {AimMove::kCup, AimMove::kSlot})
        side_by_side.push_back([&, task, move] {
          const bool slot = move == AimMove::kSlot;
          run(tag + (slot ? "-probe-slot-" : "-probe-") + task,
              {{"model", train_config}, {"scenes", p.probe_scenes}, {"lead", p.probe_lead},
               {"offset_mm", p.probe_offset_mm}, {"seed", o.seed}},
              [&] { probe_set_down(o, model_ckpt, task, move, dir / (slot ? "probe-slot" : "probe") / task); });
        });
    // The longest settings (P4's) first, so that the last to finish is short.
    for (auto task = p.tasks.rbegin(); task != p.tasks.rend(); ++task)
      for (std::uint64_t seed : p.eval_seeds)
        side_by_side.push_back([&, task = *task, seed] {
          run(tag + "-eval-" + task + "-seed" + std::to_string(seed),
              {{"model", train_config}, {"trials", p.trials}, {"budget_scale", p.budget_scale}},
              [&] {
                evaluate_round(o, model_ckpt, task, seed, dir / "eval" / ("seed" + std::to_string(seed)) / task);
              });
        });
    run_side_by_side();

    report.rounds.push_back(read_round(o, round, lead));
    // Written after every round: a long run shows its progress.
    report.report_md = o.out_dir / "report.md";
    write_text_atomically(report.report_md, report_markdown(o, report.rounds));
    write_text_atomically(o.out_dir / "report.json", report_json(report.rounds).dump(2) + "\n");
    lead = model_ckpt;
  }
  report.stages_run = ledger.stages_run();
  report.stages_skipped = ledger.stages_skipped();
  return report;
}

}  // namespace clap::eval
