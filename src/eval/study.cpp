#include "clap/eval/study.h"

#include <chrono>
#include <stdexcept>

#include "clap/common/files.h"
#include "clap/common/names.h"

namespace clap::eval {

namespace fs = std::filesystem;


StudyPreset study_preset(const std::string& name) {
  const std::vector<std::string> all = {"full",        "no-interrupt", "no-fusion",
                                        "no-feedback", "no-patches",   "no-all"};
  StudyPreset p;
  p.name = name;
  p.tasks = {"P1", "P2", "P4"};
  if (name == "smoke") {
    // Seconds to a minute: every stage runs, on a tiny corpus and model.
    p.collect_preset = "smoke";
    p.train_preset = "smoke";
    p.model_preset = "tiny";
    p.variants = all;
    p.single_task_variants = {};
    p.tasks = {"P1"};
    p.colours = {"mono"};
    p.trials = 1;
    p.image_size = 32;
    p.budget_scale = 0.3;
  } else if (name == "quick") {
    // Tens of minutes on 2 cores: the multi-task ablation on a small corpus.
    p.collect_preset = "quick";
    p.train_preset = "quick";
    p.model_preset = "small";
    p.variants = all;
    p.single_task_variants = {};
    p.colours = {"mono"};
    p.trials = 5;
    p.image_size = 64;  // the quick corpus records 64 px
  } else if (name == "paper") {
    // The paper's counts: 20 trials per setting, both colour settings,
    // single- and multi-task (Sec. IV-A). Hours on a CPU.
    p.collect_preset = "paper";
    p.train_preset = "paper";
    p.model_preset = "small";
    p.variants = all;
    p.single_task_variants = {"full", "no-all"};
    p.colours = {"mono", "poly"};
    p.trials = 20;
  } else {
    throw std::invalid_argument("unknown study preset '" + name + "' (did you mean '" +
                                closest_name(name, {"smoke", "quick", "paper"}) +
                                "'? presets: smoke, quick, paper)");
  }
  return p;
}

nlohmann::json to_json(const StudyPreset& p) {
  return {{"name", p.name},
          {"collect_preset", p.collect_preset},
          {"train_preset", p.train_preset},
          {"model_preset", p.model_preset},
          {"variants", p.variants},
          {"single_task_variants", p.single_task_variants},
          {"tasks", p.tasks},
          {"colours", p.colours},
          {"trials", p.trials},
          {"seed", p.seed},
          {"image_size", p.image_size},
          {"budget_scale", p.budget_scale}};
}

StageLedger::StageLedger(fs::path study_dir) : dir_(std::move(study_dir) / "stages") {}

bool StageLedger::done(const std::string& stage, const nlohmann::json& config) const {
  const fs::path marker = dir_ / (stage + ".json");
  if (!fs::exists(marker)) return false;
  try {
    const auto j = nlohmann::json::parse(read_text(marker));
    return j.at("config") == config;
  } catch (const std::exception&) {
    return false;  // an unreadable marker means the stage did not finish
  }
}

void StageLedger::mark_done(const std::string& stage, const nlohmann::json& config,
                            const nlohmann::json& summary) {
  nlohmann::json j = {{"stage", stage}, {"config", config}, {"summary", summary}};
  write_text_atomically(dir_ / (stage + ".json"), j.dump(2) + "\n");
}

void StageLedger::invalidate(const std::string& stage) {
  std::error_code ec;
  fs::remove(dir_ / (stage + ".json"), ec);
}

bool StageLedger::run(const std::string& stage, const nlohmann::json& config, bool force,
                      const std::function<void()>& body, const std::function<void(const std::string&)>& say) {
  if (!force && done(stage, config)) {
    say(stage + ": done already (skipping)");
    ++stages_skipped_;
    return false;
  }
  invalidate(stage);
  say(stage + " ...");
  const auto t0 = std::chrono::steady_clock::now();
  body();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  mark_done(stage, config, {{"seconds", s}});
  say(stage + ": finished in " + std::to_string(static_cast<int>(s)) + " s");
  ++stages_run_;
  return true;
}

}  // namespace clap::eval
