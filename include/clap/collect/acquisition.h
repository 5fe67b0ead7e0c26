// Demonstration acquisition in simulation (Sec. III-D): forward assembly,
// reverse-order acquisition (spawn the finished structure "built by hand",
// record the disassembly, eq. 8 offline) and the phase patches, recorded by
// tapping the Observation stream at 30 Hz.
//
// Per frame t the recorder stores the observation (both cameras, q, the
// suction command in force, the decoded regime, u_t = 1 - h_t of eq. 2), the
// action the robot actually applied after it (clipped targets + code), and the
// privileged row (cup tip xyz, pad x, y, yaw, then per block x, y, z, yaw);
// the raw 300 Hz pressure stream is stored whole.
//
// Episodes are handed to a sink one at a time, only once complete; the
// default sink writes them atomically (data::write_episode), so a collection
// killed at any moment leaves only complete episodes on disk.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "clap/collect/operator.h"
#include "clap/data/episode.h"
#include "clap/policy/policy.h"
#include "clap/runtime/chunk_executor.h"
#include "clap/sim/scene_spec.h"
#include "clap/sim/sim_config.h"
#include "clap/tasks/expert.h"

namespace clap::collect {

// What one recording is.
enum class Recording {
  kForwardFull,     // assemble from a randomised scene
  kReverseFull,     // disassemble the finished structure, then eq. (8)
  kPickPatch,       // forward: cup empty, block on the table -> block sealed and lifted
  kPlacePatch,      // recorded as a lift off the structure, then eq. (8): a placement
  // Forward: the first press lands off the face's edge and leaks; the episode
  // starts kRecoveryLeadFrames before the cup lets go of that press, so it
  // shows what to do after eq. (9) aborts a chunk: lift clear, move back over
  // the face, press again, seal, lift.
  kRecoveryPatch,
  // Forward: the approach ends off the press point, and the descent moves
  // back over it while going down; the episode starts kCorrectionLeadFrames
  // before the descent, so it shows a cup near a block but off centre closing
  // the gap as it presses, which the demonstrations' exact approaches never
  // show (docs/results.md: a learned policy that comes to rest off centre
  // presses there).
  kCorrectionPatch,
  // Forward, the same for a placement: the hover over the slot ends off the
  // set-down point (one placement of the task, drawn per take; the ones before
  // it are made exactly and not kept); the block is moved back over the point
  // and set down; the episode starts kCorrectionLeadFrames before the last
  // descent and ends when the cup has let go and risen clear.
  kPlaceCorrectionPatch,
  // Forward, the policy's own states labelled by the expert (DAgger): a
  // learned policy (RecordOptions::lead_policy) drives the arm from the start
  // pose through the executor's horizons until its first chunk that commands
  // suction within them (or lead_max_s); it runs that chunk up to a step
  // drawn from the last handover_window_steps before the suck (at most the
  // chunk's own steps before it), and the scripted expert takes over from
  // where the arm is. The episode is the expert's alone, from the handover to
  // a few frames after the lift: what to do from where the policy brings the
  // cup to press, which is beside the block more often than on it
  // (docs/results.md, "Where the press is aimed"). With
  // RecordOptions::takeover_block past the first, the lead first builds
  // that many blocks fewer one, and the handover comes at its next suck.
  kTakeoverPatch,
  // The same at the set-down: the lead policy picks and carries (through the
  // executor, eq. 9 included) until its first chunk that commands a release
  // while a block is held, and the expert takes over before that release,
  // holding the block. It carries it on over its slot at the block's height,
  // sets it down and lets go; the episode ends when the cup has risen clear.
  kPlaceTakeoverPatch,
};

// Frames a recovery patch keeps before the release that answers the leak:
// fewer than eq. (9)'s N = 4, so a chunk that starts on a leaking press
// lets go inside the steps the executor gives it.
inline constexpr int kRecoveryLeadFrames = 3;
// The missed press's distance from the contact point, drawn per take: past
// off_centre_limit_m (24 mm) the lip overhangs and leaks; under about 50 mm
// it still touches the face.
inline constexpr double kRecoveryMissMinM = 0.028, kRecoveryMissMaxM = 0.046;
// Frames a correction patch keeps before the descent, and how far off the
// approach (or the hover over the slot) ends by default, drawn per take: the
// misses a learned policy's first presses and set-downs make (10-35 mm;
// docs/results.md, runs TO and TC). Within about 15 mm of the press point a
// learned policy plans the press below the cup (docs/results.md, "Where the
// press is aimed"), so RecordOptions can draw smaller offsets.
inline constexpr int kCorrectionLeadFrames = 5;
inline constexpr double kCorrectionOffsetMinM = 0.008, kCorrectionOffsetMaxM = 0.035;
// The longest rest RecordOptions::correction_dwell_s allows.
inline constexpr double kMaxCorrectionDwellS = 5.0;
// The longest a takeover patch's lead policy drives before the expert takes
// over, and the control steps before its first suck that the handover is
// drawn from by default (0.27 s: the end of its approach, where its aim
// decides the press; earlier it moves as the demonstrations do).
inline constexpr double kTakeoverLeadDefaultS = 12.0;
inline constexpr int kHandoverWindowDefaultSteps = 8;
const char* to_string(Recording r);

struct RecordOptions {
  Recording kind = Recording::kReverseFull;
  sim::Task task = sim::Task::kP1;
  sim::Colours colours = sim::Colours::kMono;
  std::uint64_t seed = 0;            // scene, operator, disassembly targets, start pose
  data::ContactPlacement placement = data::ContactPlacement::kCentred;  // patches
  // Off-centre contact offset from the face centre. The rim reaches the edge at
  // off_centre_limit_m (24 mm); beyond ~20 mm the simulated cup (peel model,
  // sim_config.h) loses the block in transport in most takes, which a person
  // would redo, so the default stops 6 mm short of the edge. 0 = the limit.
  double off_centre_m = 0.018;
  // How far off the approach (kCorrectionPatch) or the hover over the slot
  // (kPlaceCorrectionPatch) ends, drawn uniformly per take; 0 < min <= max.
  double correction_offset_min_m = kCorrectionOffsetMinM;
  double correction_offset_max_m = kCorrectionOffsetMaxM;
  // kPlaceCorrectionPatch onto a block (other kinds ignore it): max > 0
  // draws the corrected placement from those onto a block (P2, P4; refused
  // for P1), and each block set on the pad before it stands this far off its
  // slot (m, drawn uniformly per block, in a drawn direction turned away
  // from a slot beside it): where a learned first set-down leaves it (10-15
  // mm; docs/results.md). The expert aims the corrected block at the block
  // beneath as it stands. 0 = the blocks before on their slots; 0 <= min <= max.
  double support_offset_min_m = 0.0;
  double support_offset_max_m = 0.0;
  // kCorrectionPatch: seconds the cup rests at the off hover before moving
  // back (OperatorConfig::hover_dwell_s); 0 = it moves back at once.
  double correction_dwell_s = 0.0;
  // Takeover patches: the policy that drives before the handover (not owned;
  // reset per take). In a mono scene the expert serves the block not yet
  // built nearest the cup at the handover (any block fits any slot), in a
  // poly scene the first block of the stacking order not yet built.
  policy::Policy* lead_policy = nullptr;
  // How the lead policy's chunks are run: an evaluation's executor (eq. 9's
  // abort, its low-pass), so that it reaches the states an evaluation does.
  runtime::ExecutorConfig lead_executor{.target_smoothing_s = runtime::kDefaultTargetSmoothingS};
  // The task's block the handover comes at (1 = the first): the lead policy
  // drives until the structure has one block fewer in its slots
  // (tasks::filled_slots) and the expert goes on from there; 0 draws it per
  // take from 1 to the task's blocks. The lead drives for lead_max_s a block
  // at most.
  int takeover_block = 1;
  // At a later block: the scripted expert, not the lead, builds the blocks
  // before takeover_block (from the patch's start pose, up to when its cup
  // has risen clear of the last of them), and the lead then drives that one
  // block, lead_max_s at most. Most takes led from the start fail with the
  // lead building too little; these start where a lead that got that far
  // would be, with the structure below as the expert sets it (within a few
  // mm, where the lead's is within 40).
  bool expert_builds_before = false;
  double lead_max_s = kTakeoverLeadDefaultS;
  int handover_window_steps = kHandoverWindowDefaultSteps;  // >= 0
  int image_px = 96;                 // both cameras; 0 = none
  double fovea_zoom = 0.0;           // > 0: also the "fovea" camera (sim/fovea.h) at image_px
  double max_seconds = 0.0;          // 0: 40 s a block + 20 s (forward hunting is slow)
  bool keep_raw = true;              // reverse kinds: also return the disassembly as recorded
  OperatorConfig op;                 // hunting is switched on for kForwardFull only
  tasks::ExpertConfig expert;        // mode is set from `kind`
  sim::SimConfig sim;                // image size and seed are set from the fields above
};

struct RecordResult {
  bool ok = false;                   // the demonstration completed (else `why`)
  std::string why;
  data::Episode episode;             // the training episode (reversed for reverse kinds)
  data::Episode raw;                 // reverse kinds with keep_raw: the disassembly as recorded
  double sim_seconds = 0.0;          // recorded duration
  double wall_seconds = 0.0;
  // Takeovers: when the arm was handed over (simulated s from the start), and
  // how far off it was then, horizontally: the cup tip from the served
  // block's centre (kTakeoverPatch), the held block from its slot
  // (kPlaceTakeoverPatch).
  double handover_s = 0.0;
  double handover_offset_m = 0.0;
  int handover_block = 0;            // the task's block it came at (RecordOptions::takeover_block)
};

// One demonstration. Throws std::invalid_argument for bad options only;
// a demonstration that fails (grasp given up, out of time) returns ok = false.
RecordResult record_demonstration(const RecordOptions& options);

// Where finished episodes go. The default writes OUT/<name>.hdf5 (and the raw
// disassembly under OUT/raw/).
using EpisodeSink = std::function<void(const std::string& name, const RecordResult& result)>;
EpisodeSink directory_sink(const std::filesystem::path& out);

struct CollectOptions {
  RecordOptions record;              // kind, task, colours, seed (root), image size, ...
  int episodes = 1;
  int max_attempts = 3;              // seeds tried per episode before giving up on it
  std::string name_prefix = "episode";
  bool progress = true;              // a clap::Progress line on stderr
};

struct CollectSummary {
  int written = 0, failed_attempts = 0, gave_up = 0;
  double sim_seconds = 0, wall_seconds = 0;
  std::size_t frames = 0;
  // Per written takeover patch (RecordResult::handover_s, handover_offset_m).
  struct Handover {
    Recording kind;
    double time_s, offset_m;
    int block;
  };
  std::vector<Handover> handovers;
  std::map<std::string, int> failure_reasons;  // RecordResult::why of each failed try, counted
  // A stop was asked for (clap::stop_requested()) and the collection ended
  // early: what was written is whole, the rest was not tried.
  bool stopped = false;
};

// The report of a collection, as `clap collect` prints it: counts and rates,
// each failure reason counted, and for takeovers when and how far from their
// target they were handed over (and at which block). Every line ends in '\n'.
std::string describe(const std::string& what, const CollectSummary& summary);

// `episodes` demonstrations with seeds derived from record.seed. For patch
// kinds, placement alternates centred / off-centre and the approach varies
// with the seed. A stop request ends it after the episode in hand (or its
// failed try), with `stopped` set.
CollectSummary collect(const CollectOptions& options, const EpisodeSink& sink);

// How many of each patch kind one task gets.
struct PatchCounts {
  int picks = 0;              // forward picks (half centred, half off-centre; Sec. III-D)
  int placements = 0;         // reversed placements (the same halves)
  int recoveries = 0;         // Recording::kRecoveryPatch
  int corrections = 0;        // Recording::kCorrectionPatch
  int place_corrections = 0;  // Recording::kPlaceCorrectionPatch
  int takeovers = 0;          // Recording::kTakeoverPatch (needs RecordOptions::lead_policy)
  int place_takeovers = 0;    // Recording::kPlaceTakeoverPatch (the same)
};

// The phase patches of one task, each kind from its own seed stream of `seed`.
CollectSummary collect_patches(sim::Task task, sim::Colours colours, const PatchCounts& counts,
                               std::uint64_t seed, const RecordOptions& base, const EpisodeSink& sink,
                               bool progress = true);

// Corpus presets for `clap collect --preset`.
struct CorpusPreset {
  std::string name;
  int reverse_per_task = 0;          // full reversed trajectories per task
  int forward_p2 = 0;                // forward P2 demonstrations for the dwell comparison
  int picks_per_task = 0, placements_per_task = 0;
  int recoveries_per_task = 0;       // recovery patches (Recording::kRecoveryPatch)
  int image_px = 96;
  std::vector<sim::Task> tasks{sim::Task::kP1, sim::Task::kP2, sim::Task::kP4};
};
// "smoke" (seconds), "quick" (minutes), "paper" (375 full + 192 patches, and
// 100 forward P2); throws std::invalid_argument naming the closest preset.
CorpusPreset corpus_preset(const std::string& name);

}  // namespace clap::collect
