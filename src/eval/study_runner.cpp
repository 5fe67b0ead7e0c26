#include <cstdio>
#include <functional>
#include <sstream>
#include <vector>

#include "clap/collect/acquisition.h"
#include "clap/common/files.h"
#include "clap/common/parallel.h"
#include "clap/eval/compare.h"
#include "clap/eval/evaluate.h"
#include "clap/eval/study.h"
#include "clap/eval/tables.h"
#include "clap/policy/config.h"
#include "clap/policy/native_policy.h"

namespace clap::eval {

namespace fs = std::filesystem;

namespace {

void say(const std::string& line) {
  std::fprintf(stderr, "[reproduce] %s\n", line.c_str());
  std::fflush(stderr);
}

// The checkpoint a Table II variant runs on: runtime-only variants reuse the
// model they switch at run time.
std::string model_variant_for(const std::string& variant) {
  return variant == "no-interrupt" ? "full" : variant;
}

fs::path model_dir(const fs::path& out, const std::string& variant, const std::string& regime) {
  return out / "models" / (variant + "-" + regime);
}

void collect_stage(const StudyOptions& o, const fs::path& data_dir) {
  const collect::CorpusPreset corpus = collect::corpus_preset(o.preset.collect_preset);
  fs::create_directories(data_dir);
  const collect::EpisodeSink sink = collect::directory_sink(data_dir);
  for (const auto& colour_name : o.preset.colours) {
    const sim::Colours colours = sim::colours_from_string(colour_name);
    for (const std::string& task_name : o.preset.tasks) {
      const sim::Task task = sim::task_from_string(task_name);
      collect::CollectOptions c;
      c.record.kind = collect::Recording::kReverseFull;
      c.record.task = task;
      c.record.colours = colours;
      c.record.image_px = o.preset.image_size;
      c.record.seed = derive_seed(o.preset.seed, "corpus-" + task_name + "-" + colour_name);
      c.episodes = corpus.reverse_per_task;
      c.name_prefix = "reverse_" + task_name + "_" + colour_name;
      say("collecting " + std::to_string(c.episodes) + " reversed " + task_name + " " +
          colour_name + " trajectories");
      collect::collect(c, sink);
      if (corpus.picks_per_task + corpus.placements_per_task + corpus.recoveries_per_task > 0) {
        say("collecting phase patches for " + task_name + " " + colour_name);
        collect::PatchCounts counts;
        counts.picks = corpus.picks_per_task;
        counts.placements = corpus.placements_per_task;
        counts.recoveries = corpus.recoveries_per_task;
        collect::collect_patches(task, colours, counts,
                                 derive_seed(o.preset.seed, "patches-" + task_name + colour_name),
                                 c.record, sink, true);
      }
    }
  }
}

nlohmann::json train_config_json(const StudyPreset& p, const std::string& variant,
                                 const std::string& task) {
  return {{"train_preset", p.train_preset}, {"model", p.model_preset}, {"variant", variant},
          {"task", task}, {"seed", p.seed}, {"collect", p.collect_preset},
          {"tasks", p.tasks}, {"colours", p.colours}, {"image_size", p.image_size}};
}

void train_stage(const StudyOptions& o, const fs::path& data_dir, const std::string& variant,
                 const std::string& task, const fs::path& out) {
  policy::TrainOptions t;
  t.config = policy::train_preset(o.preset.train_preset);
  t.config.model = o.preset.model_preset;
  t.config.variant = variant;
  t.config.task = task;
  t.config.seed = derive_seed(o.preset.seed, "train-" + variant + "-" + task);
  t.config.threads = o.threads;
  t.data_dir = data_dir;
  t.out_dir = out;
  // A killed training resumes from its own last checkpoint.
  t.resume = fs::exists(policy::checkpoint_file(out));
  say("training " + variant + (task.empty() ? " (multi-task)" : " (" + task + ")") + " -> " +
      out.string());
  policy::train(t);
}

}  // namespace

std::string study_report_markdown(const StudyPreset& preset, const std::vector<TrialResult>& trials) {
  std::ostringstream md;
  md << "# CLAP in simulation: Tables I and II\n\n"
     << "Preset `" << preset.name << "`, root seed " << preset.seed << ", " << preset.trials
     << " trial(s) per setting, tasks";
  for (const auto& t : preset.tasks) md << " " << t;
  md << ", colours";
  for (const auto& c : preset.colours) md << " " << c;
  md << ". The full configuration is in `config.json`, every trial in `trials.jsonl`.\n\n"
     << "## Measured (simulation)\n\n"
     << to_markdown(build_table1(trials)) << "\n"
     << to_markdown(build_table2(trials)) << "\n"
     << "## The paper (real Unitree Z1)\n\n"
     << to_markdown(paper_table1()) << "\n"
     << to_markdown(paper_table2()) << "\n";
  return md.str();
}

StudyReport run_study(const StudyOptions& o) {
  StudyReport report;
  const StudyPreset& p = o.preset;
  fs::create_directories(o.out_dir);
  write_text_atomically(o.out_dir / "config.json", to_json(p).dump(2) + "\n");
  StageLedger ledger(o.out_dir);
  const fs::path data_dir = o.out_dir / "data";

  auto run = [&](const std::string& stage, const nlohmann::json& config, const std::function<void()>& body) {
    if (o.only_stage.empty() || o.only_stage == stage) ledger.run(stage, config, o.force, body, say);
  };

  run("collect",
      {{"preset", p.collect_preset}, {"tasks", p.tasks}, {"colours", p.colours},
       {"seed", p.seed}, {"image_size", p.image_size}},
      [&] { collect_stage(o, data_dir); });

  // Models: multi-task per Table II variant, single-task per Table I row.
  std::vector<std::string> trained;
  for (const auto& v : p.variants) {
    const std::string mv = model_variant_for(v);
    if (std::find(trained.begin(), trained.end(), mv) != trained.end()) continue;
    trained.push_back(mv);
    run("train-" + mv + "-multi", train_config_json(p, mv, ""),
        [&] { train_stage(o, data_dir, mv, "", model_dir(o.out_dir, mv, "multi")); });
  }
  for (const auto& v : p.single_task_variants)
    for (const auto& task : p.tasks)
      run("train-" + v + "-" + task, train_config_json(p, v, task),
          [&] { train_stage(o, data_dir, v, task, model_dir(o.out_dir, v, task)); });

  // Evaluation: every (variant, regime, task, colours). Each setting runs
  // on one thread and shares nothing with the others: `threads` of them run
  // side by side.
  std::vector<std::function<void()>> settings;
  std::vector<fs::path> setting_dirs;
  auto eval_stage = [&](const std::string& variant, const std::string& regime,
                        const std::string& task, const std::string& colours) {
    const std::string stage = "eval-" + variant + "-" + regime + "-" + task + "-" + colours;
    const fs::path dir = o.out_dir / "eval" / stage;
    const fs::path ckpt = model_dir(o.out_dir, model_variant_for(variant),
                                    regime == "multi" ? "multi" : task);
    setting_dirs.push_back(dir);
    settings.push_back([&run, &p, stage, dir, ckpt, variant, regime, task, colours] {
      run(stage,
          {{"checkpoint", ckpt.string()}, {"trials", p.trials}, {"seed", p.seed},
           {"budget_scale", p.budget_scale}, {"image_size", p.image_size},
           {"target_smoothing_s", kDefaultTargetSmoothingS}},
          [&] {
            fs::remove_all(dir);
            PolicySource source;
            source.checkpoint = policy::checkpoint_file(ckpt);
            source.variant_override = variant;
            source.threads = 1;  // see PolicySource::threads
            source.seed = p.seed;
            SettingSpec setting;
            setting.task = sim::task_from_string(task);
            setting.colours = sim::colours_from_string(colours);
            setting.trials = p.trials;
            setting.seed = derive_seed(p.seed, "eval-" + task + "-" + colours);
            setting.regime = regime;
            setting.budget_scale = p.budget_scale;
            setting.image_size = p.image_size;
            ArtefactOptions art;
            art.out_dir = dir;
            art.trace_trials = 1;
            art.video_trials = 0;
            evaluate_setting(source, setting, art);
          });
    });
  };
  for (const auto& v : p.variants)
    for (const auto& task : p.tasks)
      for (const auto& colours : p.colours) eval_stage(v, "multi", task, colours);
  for (const auto& v : p.single_task_variants)
    for (const auto& task : p.tasks)
      for (const auto& colours : p.colours) eval_stage(v, "single", task, colours);
  run_in_parallel(settings, o.threads);
  for (const fs::path& dir : setting_dirs)
    for (const auto& t : read_trials_under(dir / "trials.jsonl")) report.trials.push_back(t);

  // Report: always rebuilt from the trials on disk.
  if (o.only_stage.empty() || o.only_stage == "report") {
    std::ostringstream jsonl;
    for (const auto& t : report.trials) jsonl << to_json(t).dump() << "\n";
    write_text_atomically(o.out_dir / "trials.jsonl", jsonl.str());
    const Table t1 = build_table1(report.trials), t2 = build_table2(report.trials);
    write_text_atomically(o.out_dir / "table1.csv", to_csv(t1));
    write_text_atomically(o.out_dir / "table2.csv", to_csv(t2));
    write_text_atomically(o.out_dir / "table1.tex", to_latex(t1));
    write_text_atomically(o.out_dir / "table2.tex", to_latex(t2));
    report.report_md = o.out_dir / "report.md";
    write_text_atomically(report.report_md, study_report_markdown(p, report.trials));
    say("report: " + report.report_md.string());
  }
  report.stages_run = ledger.stages_run();
  report.stages_skipped = ledger.stages_skipped();
  return report;
}

}  // namespace clap::eval
