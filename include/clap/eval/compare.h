// Comparing evaluation runs: the trials of each run pooled from its
// trials.jsonl files, digested per task (success, failure classes, where the
// presses and set-downs landed), and every run set against the first with the
// two-sided Fisher exact test (Sec. IV-C) on success, on each failure class
// and on the set-downs close to their slot. What `clap compare` prints, so that a figure quoted from two
// runs can be re-derived from their folders.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "clap/eval/statistics.h"

namespace clap::eval {

// Every trial of every trials.jsonl at or below `root` (a file, or a folder
// searched recursively, in path order). Throws std::runtime_error naming the
// file and line for a line that does not parse as a trial, and when `root`
// holds no trial at all: a typo must not read as a run of zero trials.
std::vector<TrialResult> read_trials_under(const std::filesystem::path& root);

// A set-down this close to a goal slot is a near miss of it; one further off
// put the block beside the structure (the blocks are 80 mm), and a median
// over those would measure where the policy wandered, not how well it aims.
inline constexpr double kNearSetDownMm = 60.0;

// A set-down this close in both place and yaw is one the tasks' tolerances can
// take: what a policy that aims to millimetres produces, counted per set-down
// so that a run can be scored before it stacks whole structures.
inline constexpr double kCloseSetDownMm = 10.0;
inline constexpr double kCloseSetDownDeg = 10.0;

// One task's trials (or all of a run's) in the figures the results quote.
struct TrialDigest {
  int trials = 0;
  int successes = 0;
  std::vector<double> success_errors_mm;  // in trial order
  std::map<char, int> failures;           // class -> count (kFailureClasses)
  int carried_and_set_down = 0;           // classes C + E: a block carried to the structure
  int aborts = 0;
  std::optional<double> first_press_median_mm;  // lateral offset of the first suction onset
  std::optional<double> best_press_median_mm;   // ... of the onset nearest a face centre
  int set_downs = 0, near_set_downs = 0;        // near: within kNearSetDownMm of a slot
  std::optional<double> near_set_down_median_mm;
  std::optional<double> near_set_down_yaw_median_deg;  // their yaw off the slot's (0..45)
  // Their miss in the pad's frame, median of its size along the pad's long
  // side and across it, over those whose trial recorded it
  // (TrialResult::set_down_along_pad_mm, set_down_across_pad_mm).
  std::optional<double> near_set_down_along_pad_median_mm, near_set_down_across_pad_median_mm;
  int close_set_downs = 0;  // within kCloseSetDownMm and kCloseSetDownDeg
  // Set-downs the cup took again where the block lay (TrialResult::
  // set_down_taken_again_s >= 0), of those whose trial recorded it (trials
  // written before it was recorded have none), and how soon after the let-go.
  int set_downs_taken_again = 0, set_downs_checked_taken_again = 0;
  std::optional<double> taken_again_median_s;
  // In the second after each let-go, over the set-downs that recorded it
  // (TrialResult::set_down_withdrawal_mm, set_down_suck_again_s): how many had
  // suction commanded again, and the lip's rise before that, median, after
  // the set-downs taken again and after the others. The same count over the
  // near set-downs alone: one far from every slot is a block not placed, and
  // taking it again is a retry, not the cup mistaking a placed block for a pick.
  int set_downs_sucked_again = 0, set_downs_checked_after_let_go = 0;
  int near_set_downs_sucked_again = 0, near_set_downs_checked_after_let_go = 0;
  std::optional<double> withdrawal_taken_again_median_mm, withdrawal_other_median_mm;
  // Goal slots filled, summed over the trials that recorded them
  // (TrialResult::slots): once settled, and the most at once during a trial.
  int slots = 0, slots_filled = 0, slots_filled_most = 0;
  std::map<std::string, int> slots_lost;  // by cause (TrialResult::slots_lost)
  // How what came nearest came at the lost block (TrialResult::slots_lost_above_mm
  // and the rest), pooled by cause over the losses that recorded it.
  struct Approach {
    std::vector<double> above_mm, aside_mm, vz_mm_s, vxy_mm_s;
  };
  std::map<std::string, Approach> slots_lost_approach;
};

TrialDigest digest(const std::vector<TrialResult>& trials);

struct RunDigest {
  std::string name;
  std::map<std::string, TrialDigest> by_task;  // "P1", "P2", "P4"
  TrialDigest all;
};

RunDigest digest_run(const std::string& name, const std::vector<TrialResult>& trials);

// One count of two runs set side by side: a count of successes, of a failure
// class, or of C + E over each run's pooled trials, of the close set-downs
// over each run's set-downs, or of the settled slots filled over each run's
// goal slots. The last two count units that share a trial, so their p-values
// are optimistic: read them as a screen, not a test.
struct CountComparison {
  std::string what;  // "success", "C", ..., "C+E", "close set-downs"
  int count_a = 0, out_of_a = 0, count_b = 0, out_of_b = 0;
  double fisher_p = 1.0;  // two-sided
};

// `b` against `a` over all tasks: success, each failure class either run
// has, C + E, the close set-downs and those taken again (either run having
// some), and the settled slots filled, over the
// tasks both runs recorded slots for (none: no such row).
std::vector<CountComparison> compare_counts(const RunDigest& a, const RunDigest& b);

// Markdown: per run a table by task (and all), then every later run against
// the first.
std::string comparison_markdown(const std::vector<RunDigest>& runs);

}  // namespace clap::eval
