// Rounds of takeover patches (DAgger): the learned policy visits its own
// states, the scripted expert labels them, and the policy is fine-tuned on
// them.
//
// A reversed demonstration's approach ends exactly over the press point and
// its carry exactly over the slot, so a policy cloned from them presses and
// lets go below wherever its cup comes to rest (docs/results.md, "Where the
// press is aimed", "Where the set-down is aimed"). Takeovers are the one
// change measured to move that closed loop: a lead checkpoint drives until it
// is about to suck (pick takeovers) or to let a carried block go (placement
// takeovers), the expert takes over from there, and only the expert's part is
// kept (collect::Recording::kTakeoverPatch, kPlaceTakeoverPatch).
//
// One round, r = 1..rounds, under OUT/round-r/:
//   takeovers/T-pick, takeovers/T-place  led by the round's lead, per task T
//   data/     links: every base episode once, every takeover so far (rounds
//             1..r) `takeover_links` times, so that the few labelled states
//             weigh against the many demonstrations
//   model/    the lead fine-tuned on data/ (policy::TrainOptions::init_from)
//   probe/T/  the set-down aim probe on the model (eval::probe_aim, kSetDown):
//             a follow ratio near 1 says the let-go still copies the cup
//   probe-slot/T/  the same with the slot moved (AimMove::kSlot): a follow
//             ratio near 0 says the let-go does not look at the slot
//   eval/seedS/T/  closed-loop trials of the model on the protocol's scenes
// and the model leads round r + 1. Every stage is recorded in OUT/stages/
// with the configuration it ran with: a second run skips finished stages, and
// a killed training resumes from its own checkpoint. OUT/report.md and
// OUT/report.json tabulate every round; OUT/config.json is what ran.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace clap::eval {

struct DaggerPreset {
  std::string name;
  std::vector<std::string> tasks{"P1", "P2", "P4"};
  int pick_takeovers = 0;    // a task, a round
  int place_takeovers = 0;   // a task, a round
  // The lead, as it drives before a handover (collect::RecordOptions): at most
  // this long a block, re-planning every `lead_executed_steps` but running a
  // release it planned within `lead_release_steps` through (run DD's recipe).
  double lead_seconds = 20.0;
  int lead_executed_steps = 10;
  int lead_release_steps = 25;
  // P2, P4 placement takeovers hand over at a block drawn per take, the
  // scripted expert having built the blocks before it (RecordOptions::
  // expert_builds_before): led from the start, most takes end with the lead
  // having built too little.
  bool expert_builds_before = true;
  int takeover_links = 2;    // each takeover episode counts this many times in training
  std::string train_preset = "paper";
  std::int64_t steps = 4000;
  double lr = 1e-4;          // cosine peak (floor a tenth of it)
  bool fp32 = true;          // bf16 autocast off: fine-tuning steps are small
  int probe_scenes = 20;     // the set-down probe, a task
  int probe_lead = 25;       // frames before the expert's let-go: at its hover
  double probe_offset_mm = 15.0;
  int trials = 20;           // closed-loop trials a task and seed
  std::vector<std::uint64_t> eval_seeds{0, 1};
  double budget_scale = 1.0;
};

// "smoke" (a minute: one take of each kind on P1, a few steps, one trial) or
// "round" (the measured recipe: 150 placement and 100 pick takeovers a task,
// 4,000 steps, 20 probe scenes and 40 trials a task). Throws
// std::invalid_argument naming the closest preset.
DaggerPreset dagger_preset(const std::string& name);
nlohmann::json to_json(const DaggerPreset& preset);

struct DaggerOptions {
  DaggerPreset preset;
  std::filesystem::path lead;        // round 1's lead: a checkpoint file or training folder
  std::filesystem::path base_data;   // the corpus every round trains on besides the takeovers
  std::filesystem::path validation;  // held-out episodes for training ("": none)
  std::filesystem::path out_dir;
  int rounds = 1;
  std::uint64_t seed = 0;            // root of every collection, training and flow-noise seed
  int threads = 2;                   // training threads; also how many collections, probes and trial
                                     // settings (one thread each) run side by side
  bool force = false;                // re-run finished stages
};

// One task's closed-loop figures of one round, over its evaluation seeds.
struct DaggerTaskResult {
  int successes = 0, trials = 0;
  std::map<char, int> failures;      // C, W, E, N, F
  int slots_filled = 0, slots = 0;
  double set_down_lateral_mm_median = 0.0;  // over the seeds' medians; NaN when none
  double follow_median = 0.0;        // the set-down probe, the cup moved; NaN when it measured none
  double slot_follow_median = 0.0;   // the set-down probe, the slot moved; NaN when it measured none
  int takeovers = 0;                 // written this round (pick + place)
};

struct DaggerRound {
  int round = 0;
  std::filesystem::path lead, model;
  std::map<std::string, DaggerTaskResult> tasks;
};

struct DaggerReport {
  std::vector<DaggerRound> rounds;
  std::filesystem::path report_md;
  int stages_run = 0, stages_skipped = 0;
};

// Runs the rounds. Throws std::invalid_argument for a missing lead or base
// corpus, or a lead whose images the recording cannot give; errors of the
// stages themselves propagate (a finished stage stays finished).
DaggerReport run_dagger(const DaggerOptions& options);

// The training folder of a round: `out` is emptied, then holds a link to
// every *.h5 / *.hdf5 under `base` (raw/ folders left out: their disassemblies
// train nothing) and `links` links to every one under each of `takeovers`.
// Returns the number of links made (data::link_mixture). Throws
// std::invalid_argument for a missing folder or links < 1.
int link_training_data(const std::filesystem::path& base,
                       const std::vector<std::filesystem::path>& takeovers, int links,
                       const std::filesystem::path& out);

}  // namespace clap::eval
