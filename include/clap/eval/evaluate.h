// Evaluating one setting (task x colours) of the protocol (Sec. IV-A): N
// scenes from the evaluation-pose generator, one closed-loop trial each, and
// the artefacts a person looks at. Shared by `clap eval`, `clap reproduce`
// and `clap demo`.
//
// Artefacts under `out_dir` (when set):
//   trials.jsonl                     one JSON object per trial (appended)
//   trace_<method>_<task>_<i>.png    decoded contact state over a trial (Fig. 3b)
//   trial_<method>_<task>_<i>.mp4    head | wrist video with the regime overlaid
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "clap/eval/statistics.h"
#include "clap/policy/policy.h"
#include "clap/eval/trial.h"

namespace clap::policy {
class NativePolicy;
}
namespace clap::tasks {
class ScriptedExpert;
}

namespace clap::eval {

// Where the actions come from.
struct PolicySource {
  std::filesystem::path checkpoint;  // a NativePolicy checkpoint, or
  bool expert = false;               // the scripted expert (privileged state)
  // Runtime variant on top of the checkpoint's own (only `no-interrupt` over
  // a model trained as `full` differs at run time; see policy/config.h).
  std::string variant_override;
  // One torch thread: inference shares two cores with physics and the
  // renderer, and OpenMP threads that spin on a busy machine cost 10-100x.
  int threads = 1;
  std::uint64_t seed = 0;            // flow-noise stream
  double noise_scale = 1.0;          // policy::NativePolicy::Options::noise_scale
  int euler_steps = 0;               // policy::NativePolicy::Options::euler_steps (0: the checkpoint's)
  double expert_perception_error_m = 0.0;  // tasks::ExpertConfig::perception_error_m
  double expert_side_gap_m = 0.0;          // tasks::ExpertConfig::side_gap_m
  double expert_side_approach_m = 0.0;     // tasks::ExpertConfig::side_approach_m
};

// Owns whichever policy a trial uses: the checkpoint's NativePolicy, loaded
// once, or a scripted expert made for each trial's robot (it reads that
// robot's privileged state). Throws CheckpointError for a bad checkpoint and
// std::invalid_argument for a variant the checkpoint cannot run as.
class PolicyFactory {
 public:
  explicit PolicyFactory(const PolicySource& source);
  ~PolicyFactory();
  PolicyFactory(const PolicyFactory&) = delete;
  PolicyFactory& operator=(const PolicyFactory&) = delete;

  const std::string& variant() const { return variant_; }
  // The fovea zoom the checkpoint reads (0: none): the simulator renders it.
  double fovea_zoom() const;
  std::string method() const;  // "expert" or the variant
  // The loaded checkpoint (null for the expert).
  const policy::NativePolicy* native() const { return native_.get(); }
  policy::Policy& for_robot(const sim::SimRobot& robot);

 private:
  PolicySource source_;
  std::string variant_;
  std::unique_ptr<policy::NativePolicy> native_;
  std::unique_ptr<tasks::ScriptedExpert> expert_;
};

using runtime::kDefaultTargetSmoothingS;

struct SettingSpec {
  sim::Task task = sim::Task::kP1;
  sim::Colours colours = sim::Colours::kMono;
  int trials = 20;
  std::uint64_t seed = 0;       // evaluation scenes and simulator noise
  std::string regime = "multi"; // "single" or "multi": the label in Table I
  double budget_scale = 1.0;    // scales the task's time budget
  int image_size = 96;          // camera resolution given to the policy
  double target_smoothing_s = kDefaultTargetSmoothingS;  // runtime::ExecutorConfig's
  // Steps of each chunk run before re-inferring (runtime::ExecutorConfig's;
  // the paper's K/2 = 25). Fewer re-infer sooner from a fresh observation.
  int executed_steps = policy::kExecutedSteps;
  // Re-plan near contact (runtime::ExecutorConfig::contact_steps; 0 = off).
  int contact_steps = 0;
  // Run through a release planned this far ahead (runtime::ExecutorConfig::release_steps; 0 = off).
  int release_steps = 0;
  // Run only this trial of the `trials` scenes, exactly as it runs among
  // them (its scene, simulator seed and policy noise), e.g. to film it.
  std::optional<int> only_trial;
};

struct ArtefactOptions {
  std::filesystem::path out_dir;  // empty: write nothing
  int video_trials = 0;           // first N trials run get an MP4
  int trace_trials = 1;           // first N trials run get a contact-trace PNG
  int video_width = 320;          // per camera
  int video_height = 240;
  bool progress = true;           // clap::Progress on stderr
};

struct SettingResult {
  std::vector<TrialResult> trials;
  SettingSummary summary;
  std::vector<int> abort_reaction_steps;  // over every abort of every trial
  double mean_inference_ms = 0.0;
  double max_inference_ms = 0.0;
  std::vector<std::filesystem::path> videos, traces;
};

// The executor configuration a variant implies (abort on/off).
runtime::ExecutorConfig executor_for_variant(const std::string& variant);

// Runs the setting. Throws std::runtime_error / CheckpointError for a bad
// source; never in the middle of the loop.
SettingResult evaluate_setting(const PolicySource& source, const SettingSpec& setting,
                               const ArtefactOptions& artefacts = {});

nlohmann::json to_json(const TrialResult& trial);
TrialResult trial_from_json(const nlohmann::json& j);
// The summary `clap eval --json` prints: success_rate, error_mm_mean,
// error_mm_std, failures by class, aborts.
nlohmann::json summary_json(const SettingResult& result);

// Fig. 3b: the decoded regime and the board voltage over one trial, with tau_l
// and tau_h, suction command and abort marks.
void write_contact_trace_png(const std::filesystem::path& path, const std::vector<TraceSample>& trace,
                             const std::string& title);

}  // namespace clap::eval
