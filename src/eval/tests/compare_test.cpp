#include "clap/eval/compare.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

#include "clap/eval/evaluate.h"

namespace clap::eval {
namespace {

namespace fs = std::filesystem;

TrialResult trial(const std::string& task, char cls, std::optional<double> first_press = std::nullopt,
                  std::vector<double> set_downs = {}, std::vector<double> set_down_yaws = {}) {
  TrialResult t;
  t.task = task;
  t.success = cls == '-';
  t.error_mm = t.success ? 7.5 : 300.0;
  t.failure_class = cls;
  t.aborts = 2;
  t.first_press_lateral_mm = first_press;
  t.best_press_lateral_mm = first_press;
  t.set_down_lateral_mm = std::move(set_downs);
  t.set_down_yaw_deg = std::move(set_down_yaws);
  return t;
}

void write_jsonl(const fs::path& file, const std::vector<TrialResult>& trials) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file);
  for (const auto& t : trials) out << to_json(t).dump() << "\n";
}

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("clap-compare-" + name);
  fs::remove_all(dir);
  return dir;
}

// The digest counts classes, C + E, the near set-downs and the close ones,
// and its medians leave out what is not there (no press, no yaw recorded) or
// too far off to be aimed (a set-down beside the structure).
TEST(CompareRuns, DigestCountsClassesAndTakesMediansOfWhatIsThere) {
  const std::vector<TrialResult> ts = {
      trial("P1", '-', 4.0, {3.0}, {2.0}), trial("P1", 'C', 20.0, {12.0, 70.0}, {5.0, 1.0}),
      trial("P1", 'E', 30.0, {24.0, 8.0}, {30.0, 20.0}), trial("P1", 'C', 25.0, {6.0}),
      trial("P1", 'N', 40.0), trial("P1", 'F')};
  const TrialDigest d = digest(ts);
  EXPECT_EQ(d.trials, 6);
  EXPECT_EQ(d.successes, 1);
  EXPECT_EQ(d.success_errors_mm, std::vector<double>{7.5});
  EXPECT_EQ(d.failures.at('C'), 2);
  EXPECT_EQ(d.failures.at('N'), 1);
  EXPECT_EQ(d.failures.count('W'), 0u);
  EXPECT_EQ(d.carried_and_set_down, 3);
  EXPECT_EQ(d.aborts, 12);
  EXPECT_DOUBLE_EQ(*d.first_press_median_mm, 25.0);  // of 4, 20, 25, 30, 40
  EXPECT_EQ(d.set_downs, 6);
  EXPECT_EQ(d.near_set_downs, 5);
  EXPECT_DOUBLE_EQ(*d.near_set_down_median_mm, 8.0);  // of 3, 6, 8, 12, 24; 70 is beside the structure
  EXPECT_DOUBLE_EQ(*d.near_set_down_yaw_median_deg, 12.5);  // of 2, 5, 20, 30; the 6 mm one has no yaw
  EXPECT_EQ(d.close_set_downs, 1);  // 3 mm at 2 deg; 8 mm is 20 deg off, 12 mm too far, 6 mm of unknown yaw
  EXPECT_FALSE(digest({trial("P2", 'F')}).first_press_median_mm.has_value());
}

// A run pooled from two seeds' folders, against another: the p-values are the
// Fisher test's on the pooled counts, for success, each class and C + E.
TEST(CompareRuns, PoolsTheFoldersAndTestsEveryCountWithFisher) {
  const fs::path root = scratch("pool");
  write_jsonl(root / "a-seed0" / "P1" / "trials.jsonl", {trial("P1", 'N'), trial("P1", 'N'), trial("P1", '-')});
  write_jsonl(root / "a-seed0" / "P2" / "trials.jsonl", {trial("P2", 'N')});
  write_jsonl(root / "a-seed1" / "P1" / "trials.jsonl", {trial("P1", 'F'), trial("P1", 'N')});
  write_jsonl(root / "b" / "trials.jsonl",
              {trial("P1", 'C', 5.0, {4.0, 30.0}, {3.0, 3.0}), trial("P1", 'C'), trial("P1", 'C'), trial("P2", 'N'),
               trial("P2", 'F'), trial("P2", '-', 5.0, {2.0}, {1.0})});
  std::vector<TrialResult> a = read_trials_under(root / "a-seed0");
  for (auto& t : read_trials_under(root / "a-seed1")) a.push_back(t);
  const RunDigest ra = digest_run("A", a), rb = digest_run("B", read_trials_under(root / "b"));
  EXPECT_EQ(ra.all.trials, 6);
  EXPECT_EQ(ra.by_task.at("P1").trials, 5);
  EXPECT_EQ(ra.by_task.at("P2").failures.at('N'), 1);

  const auto counts = compare_counts(ra, rb);
  std::map<std::string, CountComparison> by;
  for (const auto& c : counts) by[c.what] = c;
  ASSERT_EQ(by.size(), 6u);  // success, C, N, F, C+E (no run has W or E), close set-downs
  EXPECT_EQ(by.at("N").count_a, 4);
  EXPECT_EQ(by.at("N").count_b, 1);
  EXPECT_DOUBLE_EQ(by.at("N").fisher_p, fisher_exact_two_sided(4, 6, 1, 6));
  EXPECT_DOUBLE_EQ(by.at("C+E").fisher_p, fisher_exact_two_sided(0, 6, 3, 6));
  EXPECT_DOUBLE_EQ(by.at("success").fisher_p, fisher_exact_two_sided(1, 6, 1, 6));
  // Over the set-downs, not the trials: B's 2 of 3 against A's none.
  EXPECT_EQ(by.at("close set-downs").count_b, 2);
  EXPECT_EQ(by.at("close set-downs").out_of_b, 3);
  EXPECT_EQ(by.at("close set-downs").out_of_a, 0);

  const std::string md = comparison_markdown({ra, rb});
  EXPECT_NE(md.find("### B against A"), std::string::npos) << md;
  EXPECT_NE(md.find("| N | 4/6 | 1/6 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| close set-downs | 0/0 | 2/3 |"), std::string::npos) << md;
  fs::remove_all(root);
}

// The slots a run's trials filled are summed by task and over the run, and
// tested over the tasks both runs recorded them for: trials written before
// carry none.
TEST(CompareRuns, SlotsFilledAreSummedAndTestedWhenBothRunsRecordThem) {
  auto with_slots = [](TrialResult t, int slots, int filled, int most) {
    t.slots = slots, t.slots_filled = filled, t.slots_filled_most = most;
    return t;
  };
  const std::vector<TrialResult> a = {with_slots(trial("P2", 'C'), 2, 1, 2), with_slots(trial("P2", 'F'), 2, 0, 1),
                                      with_slots(trial("P4", 'E'), 4, 2, 3), with_slots(trial("P1", '-'), 1, 1, 1)};
  const std::vector<TrialResult> b = {with_slots(trial("P2", 'F'), 2, 0, 0), with_slots(trial("P4", 'F'), 4, 0, 1)};
  const RunDigest ra = digest_run("A", a), rb = digest_run("B", b), old = digest_run("old", {trial("P2", 'F')});
  EXPECT_EQ(ra.by_task.at("P2").slots, 4);
  EXPECT_EQ(ra.by_task.at("P2").slots_filled, 1);
  EXPECT_EQ(ra.by_task.at("P2").slots_filled_most, 3);
  EXPECT_EQ(ra.all.slots, 9);
  EXPECT_EQ(ra.all.slots_filled, 4);
  EXPECT_EQ(ra.all.slots_filled_most, 7);

  std::map<std::string, CountComparison> by;
  for (const auto& c : compare_counts(ra, rb)) by[c.what] = c;
  // Over P2 and P4 only: B has no P1 trial, and A's easy P1 slot would tilt the test.
  ASSERT_EQ(by.count("slots filled"), 1u);
  EXPECT_EQ(by.at("slots filled").count_a, 3);
  EXPECT_EQ(by.at("slots filled").out_of_a, 8);
  EXPECT_EQ(by.at("slots filled").count_b, 0);
  EXPECT_EQ(by.at("slots filled").out_of_b, 6);
  EXPECT_DOUBLE_EQ(by.at("slots filled").fisher_p, fisher_exact_two_sided(3, 8, 0, 6));
  for (const auto& c : compare_counts(old, rb)) EXPECT_NE(c.what, "slots filled");

  const std::string md = comparison_markdown({ra, old});
  EXPECT_NE(md.find("| 4, 7 of 9 |"), std::string::npos) << md;  // A, all tasks
  EXPECT_NE(md.find("| 0 | - | 2.0 |"), std::string::npos) << md;  // old: no close set-down, slots not recorded
  EXPECT_EQ(md.find("Slots lost"), std::string::npos) << md;       // none recorded, no line
}

// What took the built blocks out of their slots is counted by cause over a
// run, and listed under its table.
TEST(CompareRuns, SlotsLostAreCountedByCause) {
  auto losing = [](TrialResult t, std::vector<std::string> lost) {
    t.slots_lost = std::move(lost);
    return t;
  };
  // The P4 trial says how each came; the P2 one was written before that was recorded.
  TrialResult p4 = losing(trial("P4", 'E'), {"held_block", "support_lost", "held_block"});
  p4.slots_lost_above_mm = {80.0, 0.0, 40.0};
  p4.slots_lost_aside_mm = {0.0, 5.0, 20.0};
  p4.slots_lost_vz_mm_s = {-300.0, 0.0, -100.0};
  p4.slots_lost_vxy_mm_s = {0.0, 0.0, 60.0};
  const RunDigest r = digest_run("A", {p4, losing(trial("P2", 'E'), {"cup"}), trial("P2", 'F')});
  EXPECT_EQ(r.all.slots_lost, (std::map<std::string, int>{{"cup", 1}, {"held_block", 2}, {"support_lost", 1}}));
  EXPECT_EQ(r.by_task.at("P2").slots_lost, (std::map<std::string, int>{{"cup", 1}}));
  ASSERT_EQ(r.all.slots_lost_approach.count("held_block"), 1u);
  EXPECT_EQ(r.all.slots_lost_approach.at("held_block").above_mm, (std::vector<double>{80.0, 40.0}));
  EXPECT_EQ(r.all.slots_lost_approach.at("support_lost").vz_mm_s, (std::vector<double>{0.0}));
  EXPECT_EQ(r.all.slots_lost_approach.count("cup"), 0u);
  const std::string md = comparison_markdown({r});
  EXPECT_NE(md.find("Slots lost, by what took the block out (tasks::slot_losses): cup 1, held_block 2, support_lost 1."),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("How the carried block's centre came at the block it took out (2 losses; median (quartiles), "
                    "at its nearest): 60 (50 to 70) mm above its centre, 10 (5 to 15) mm aside; moving -200 (-250 to "
                    "-150) mm/s vertically, 30 (15 to 45) mm/s horizontally."),
            std::string::npos)
      << md;
  EXPECT_EQ(md.find("the empty cup's lip"), std::string::npos) << md;  // none recorded how
}

// The set-downs taken again where the block lay are counted over the
// set-downs whose trials recorded it, their delay's median reported, and
// tested between runs that both recorded it.
TEST(CompareRuns, SetDownsTakenAgainAreCountedAndTested) {
  auto taking = [](TrialResult t, std::vector<double> again) {
    t.set_down_taken_again_s = std::move(again);
    return t;
  };
  const RunDigest a = digest_run("A", {taking(trial("P1", 'E', 5.0, {9.0, 8.9}), {0.4, -1.0}),
                                       taking(trial("P1", 'C', 5.0, {12.0, 30.0}), {1.2, -1.0}),
                                       trial("P1", 'C', 5.0, {15.0})});  // written before: not checked
  EXPECT_EQ(a.all.set_downs, 5);
  EXPECT_EQ(a.all.set_downs_checked_taken_again, 4);
  EXPECT_EQ(a.all.set_downs_taken_again, 2);
  EXPECT_DOUBLE_EQ(*a.all.taken_again_median_s, 0.8);
  const RunDigest b = digest_run("B", {taking(trial("P1", 'C', 5.0, {9.0}), {-1.0})});
  EXPECT_EQ(b.all.set_downs_taken_again, 0);
  EXPECT_FALSE(b.all.taken_again_median_s.has_value());
  const auto counts = compare_counts(a, b);
  const auto row = std::find_if(counts.begin(), counts.end(),
                                [](const CountComparison& c) { return c.what == "set-downs taken again"; });
  ASSERT_NE(row, counts.end());
  EXPECT_EQ(row->count_a, 2);
  EXPECT_EQ(row->out_of_a, 4);
  EXPECT_EQ(row->count_b, 0);
  EXPECT_EQ(row->out_of_b, 1);
  const std::string md = comparison_markdown({a, b});
  EXPECT_NE(md.find("Set-downs the cup took again where the block lay (tasks::SetDownGeometry::taken_again_s): 2 of 4, "
                    "a median 0.8 s after the let-go."),
            std::string::npos)
      << md;
  // A run that never recorded it is not compared on it.
  const RunDigest old = digest_run("C", {trial("P1", 'C', 5.0, {9.0})});
  for (const auto& c : compare_counts(a, old)) EXPECT_NE(c.what, "set-downs taken again");
  // A trial's JSON line keeps them.
  const TrialResult back = trial_from_json(to_json(taking(trial("P1", 'E'), {0.4, -1.0})));
  EXPECT_EQ(back.set_down_taken_again_s, (std::vector<double>{0.4, -1.0}));
}

// What the cup did after each let-go: suction back within the second counted
// over the set-downs that recorded it, the lip's rise split by whether the
// set-down was taken again, tested between runs that both recorded it, and
// kept in a trial's JSON line.
TEST(CompareRuns, WhatTheCupDidAfterTheLetGoIsCountedAndTested) {
  auto after = [](TrialResult t, std::vector<double> again, std::vector<double> rise, std::vector<double> suck) {
    t.set_down_taken_again_s = std::move(again);
    t.set_down_withdrawal_mm = std::move(rise);
    t.set_down_suck_again_s = std::move(suck);
    return t;
  };
  const RunDigest a = digest_run("A", {after(trial("P1", 'E', 5.0, {9.0, 8.9}), {0.4, -1.0}, {2.0, 60.0}, {0.3, -1.0}),
                                       // the second set-down's trial ended within the second: not checked
                                       after(trial("P1", 'C', 5.0, {12.0, 20.0}), {0.5, -1.0}, {4.0, -1.0}, {0.2, -1.0}),
                                       after(trial("P1", 'E', 5.0, {200.0}), {0.6}, {3.0}, {0.1}),
                                       trial("P1", 'C', 5.0, {15.0})});  // written before: not checked
  EXPECT_EQ(a.all.set_downs_checked_after_let_go, 4);
  EXPECT_EQ(a.all.set_downs_sucked_again, 3);
  // The far set-down (200 mm from every slot) is left out of the near count.
  EXPECT_EQ(a.all.near_set_downs_checked_after_let_go, 3);
  EXPECT_EQ(a.all.near_set_downs_sucked_again, 2);
  EXPECT_DOUBLE_EQ(*a.all.withdrawal_taken_again_median_mm, 3.0);
  EXPECT_DOUBLE_EQ(*a.all.withdrawal_other_median_mm, 60.0);
  const RunDigest b = digest_run("B", {after(trial("P1", 'C', 5.0, {9.0, 7.0}), {-1.0, -1.0}, {50.0, 70.0}, {-1.0, -1.0})});
  EXPECT_EQ(b.all.set_downs_sucked_again, 0);
  EXPECT_FALSE(b.all.withdrawal_taken_again_median_mm.has_value());
  const auto counts = compare_counts(a, b);
  const auto row = std::find_if(counts.begin(), counts.end(), [](const CountComparison& c) {
    return c.what == "set-downs sucked again within 1 s";
  });
  ASSERT_NE(row, counts.end());
  EXPECT_EQ(row->count_a, 3);
  EXPECT_EQ(row->out_of_a, 4);
  EXPECT_EQ(row->count_b, 0);
  EXPECT_EQ(row->out_of_b, 2);
  const auto near_row = std::find_if(counts.begin(), counts.end(), [](const CountComparison& c) {
    return c.what == "near set-downs sucked again within 1 s";
  });
  ASSERT_NE(near_row, counts.end());
  EXPECT_EQ(near_row->count_a, 2);
  EXPECT_EQ(near_row->out_of_a, 3);
  const std::string md = comparison_markdown({a, b});
  EXPECT_NE(md.find("suction came back on 3 of 4 set-downs (2 of the 3 within 60 mm of a slot); before it the lip "
                    "rose a median 3.0 mm after those taken again, 60.0 mm after the others."),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("suction came back on 0 of 2 set-downs (0 of the 2 within 60 mm of a slot); before it the lip "
                    "rose a median 60.0 mm after the others."),
            std::string::npos)
      << md;
  const RunDigest old = digest_run("C", {trial("P1", 'C', 5.0, {9.0})});
  for (const auto& c : compare_counts(a, old)) EXPECT_NE(c.what, "set-downs sucked again within 1 s");
  const TrialResult back = trial_from_json(to_json(after(trial("P1", 'E'), {0.4}, {2.5}, {0.3})));
  EXPECT_EQ(back.set_down_withdrawal_mm, (std::vector<double>{2.5}));
  EXPECT_EQ(back.set_down_suck_again_s, (std::vector<double>{0.3}));
}

// The near set-downs' miss in the pad's frame: medians of its size along the
// pad and across, per task, over the trials that recorded it; a far set-down
// and a trial written before it was recorded are left out.
TEST(CompareRuns, NearSetDownsAreSplitAlongAndAcrossThePad) {
  auto in_pad = [](TrialResult t, std::vector<double> along, std::vector<double> across) {
    t.set_down_along_pad_mm = std::move(along);
    t.set_down_across_pad_mm = std::move(across);
    return t;
  };
  const RunDigest r = digest_run("A", {in_pad(trial("P4", 'E', 5.0, {20.0, 200.0}), {-18.0, 150.0}, {9.0, 120.0}),
                                       in_pad(trial("P4", 'C', 5.0, {10.0}), {6.0}, {-8.0}),
                                       in_pad(trial("P4", 'C', 5.0, {12.0}), {-10.0}, {4.0}),
                                       trial("P4", 'C', 5.0, {30.0})});  // written before: not counted
  const TrialDigest& d = r.by_task.at("P4");
  EXPECT_DOUBLE_EQ(*d.near_set_down_along_pad_median_mm, 10.0);
  EXPECT_DOUBLE_EQ(*d.near_set_down_across_pad_median_mm, 8.0);
  const std::string md = comparison_markdown({r});
  EXPECT_NE(md.find("the median miss along the pad's long side and across it: P4 10.0 and 8.0 mm."), std::string::npos)
      << md;
  const RunDigest old = digest_run("B", {trial("P1", 'C', 5.0, {9.0})});
  EXPECT_FALSE(old.by_task.at("P1").near_set_down_along_pad_median_mm.has_value());
  EXPECT_EQ(comparison_markdown({old}).find("in the pad's frame"), std::string::npos);
}

// A folder with no trials, and a corrupt line, are errors that say where:
// neither may read as a run that simply failed every trial.
TEST(CompareRuns, EmptyFoldersAndCorruptLinesAreNamedErrors) {
  const fs::path root = scratch("bad");
  fs::create_directories(root / "empty");
  EXPECT_THROW(read_trials_under(root / "empty"), std::runtime_error);
  EXPECT_THROW(read_trials_under(root / "missing"), std::runtime_error);
  write_jsonl(root / "cut" / "trials.jsonl", {trial("P1", 'N')});
  std::ofstream(root / "cut" / "trials.jsonl", std::ios::app) << "{\"task\": \"P1\", \"succ";
  try {
    read_trials_under(root / "cut");
    FAIL() << "a truncated line was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("trials.jsonl:2"), std::string::npos) << e.what();
  }
  fs::remove_all(root);
}

}  // namespace
}  // namespace clap::eval
