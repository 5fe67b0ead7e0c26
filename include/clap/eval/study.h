// `clap reproduce`: the whole study of the paper in simulation, as a
// pipeline of named stages (collect -> train every variant -> evaluate every
// setting -> report). Each stage writes its outputs and then a marker
// `stages/<name>.json` holding the configuration it ran with; a re-run skips
// every stage whose marker matches its configuration, so an interrupted
// study resumes from the first unfinished stage, and any stage can be re-run
// alone (`--only STAGE`, `--force`).
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "clap/eval/statistics.h"

namespace clap::eval {

// What a preset runs (DESIGN.md §5). Every field is written to config.json.
struct StudyPreset {
  std::string name;                 // smoke | quick | paper
  std::string collect_preset;       // corpus size (clap collect --preset)
  std::string train_preset;         // clap train --preset
  std::string model_preset;         // model size
  std::vector<std::string> variants;          // Table II rows trained and evaluated (multi-task)
  std::vector<std::string> single_task_variants;  // Table I single-task rows (trained per task)
  std::vector<std::string> tasks;   // P1, P2, P4
  std::vector<std::string> colours; // mono, poly
  int trials = 20;                  // per setting (Sec. IV-A)
  std::uint64_t seed = 0;           // root seed of the whole study
  int image_size = 96;
  double budget_scale = 1.0;        // scales trial_budget_s (smoke runs shorter trials)
};

// Throws std::invalid_argument naming the closest preset on a typo.
StudyPreset study_preset(const std::string& name);
nlohmann::json to_json(const StudyPreset& preset);

// One stage's bookkeeping.
class StageLedger {
 public:
  explicit StageLedger(std::filesystem::path study_dir);
  // True if `stage` finished with exactly this configuration.
  bool done(const std::string& stage, const nlohmann::json& config) const;
  void mark_done(const std::string& stage, const nlohmann::json& config,
                 const nlohmann::json& summary = {});
  void invalidate(const std::string& stage);
  // Runs `body` as `stage` unless it finished with exactly `config` (and not
  // `force`): the stage is invalidated first and marked done, with its wall
  // time, only when `body` returns, so a stage killed or failed half-way runs
  // again. `say` hears what happens. Returns whether `body` ran. Stages may
  // run on several threads at once.
  bool run(const std::string& stage, const nlohmann::json& config, bool force, const std::function<void()>& body,
           const std::function<void(const std::string&)>& say);
  // What run() has done so far: stages whose body ran, and stages found done.
  int stages_run() const { return stages_run_.load(); }
  int stages_skipped() const { return stages_skipped_.load(); }

 private:
  std::filesystem::path dir_;
  std::atomic<int> stages_run_{0}, stages_skipped_{0};
};

}  // namespace clap::eval

namespace clap::eval {

struct StudyOptions {
  StudyPreset preset;
  std::filesystem::path out_dir;     // everything goes under here
  std::string only_stage;            // run just this stage (others must be done), "" = all
  bool force = false;                // re-run stages even if their marker matches
  int threads = 2;                   // training threads; also how many evaluation settings run side by side
};

struct StudyReport {
  std::vector<TrialResult> trials;   // every trial of every evaluation stage
  std::filesystem::path report_md;   // OUT/report.md
  int stages_run = 0, stages_skipped = 0;
};

// Runs (or resumes) the whole study:
//   collect                     the corpus: reversed full trajectories + phase patches
//   train-<variant>-multi       one multi-task checkpoint per Table II variant that needs a
//                               model (`no-interrupt` runs the `full` checkpoint without abort:
//                               the two differ only in when correction may occur, Sec. IV-C)
//   train-<variant>-<task>      single-task checkpoints (Table I), where the preset says
//   eval-<variant>-<regime>-<task>-<colours>   20 (preset) trials each
//   report                      Tables I and II (Markdown, CSV, LaTeX), trials.jsonl,
//                               config.json, the paper's figures beside ours
StudyReport run_study(const StudyOptions& options);

// Renders the report from per-trial results (also used by `clap report`).
std::string study_report_markdown(const StudyPreset& preset, const std::vector<TrialResult>& trials);

}  // namespace clap::eval
