#include "clap/eval/compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "clap/data/analysis.h"
#include "clap/eval/evaluate.h"
#include "clap/tasks/judge.h"

namespace clap::eval {

namespace fs = std::filesystem;

namespace {

std::optional<double> median(std::vector<double> v) {
  if (v.empty()) return std::nullopt;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void append_file(const fs::path& file, std::vector<TrialResult>& out) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    try {
      out.push_back(trial_from_json(nlohmann::json::parse(line)));
    } catch (const std::exception& e) {
      throw std::runtime_error(file.string() + ":" + std::to_string(number) + ": not a trial: " + e.what());
    }
  }
}

std::string fixed(const std::optional<double>& v, int decimals = 1) {
  if (!v) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, *v);
  return buf;
}

// "median (q25 to q75)", whole numbers: the spread matters more than the decimals.
std::string median_and_quartiles(const std::vector<double>& v) {
  const data::Quartiles q = data::quartiles(v);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.0f (%.0f to %.0f)", q.median, q.q25, q.q75);
  return buf;
}

std::string p_value(double p) {
  char buf[32];
  if (p < 0.001)
    std::snprintf(buf, sizeof buf, "%.1e", p);
  else
    std::snprintf(buf, sizeof buf, "%.3f", p);
  return buf;
}

std::string classes(const std::map<char, int>& failures) {
  std::string s;
  for (const char* c = kFailureClasses; *c; ++c) {
    const auto it = failures.find(*c);
    if (it == failures.end()) continue;
    if (!s.empty()) s += ", ";
    s += std::string(1, *c) + " " + std::to_string(it->second);
  }
  return s.empty() ? "-" : s;
}

void digest_row(std::ostringstream& md, const std::string& label, const TrialDigest& d) {
  std::string errors;
  for (double e : d.success_errors_mm) errors += (errors.empty() ? " (" : ", ") + fixed(e);
  if (!errors.empty()) errors += " mm)";
  char aborts[32];
  std::snprintf(aborts, sizeof aborts, "%.1f", d.trials ? double(d.aborts) / d.trials : 0.0);
  md << "| " << label << " | " << d.successes << "/" << d.trials << errors << " | " << classes(d.failures)
     << " | " << d.carried_and_set_down << " | " << fixed(d.first_press_median_mm) << " | "
     << fixed(d.best_press_median_mm) << " | " << fixed(d.near_set_down_median_mm) << ", "
     << fixed(d.near_set_down_yaw_median_deg) << " (" << d.near_set_downs << " of " << d.set_downs << ") | "
     << d.close_set_downs << " | ";
  if (d.slots > 0)
    md << d.slots_filled << ", " << d.slots_filled_most << " of " << d.slots;
  else
    md << "-";
  md << " | " << aborts << " |\n";
}

}  // namespace

std::vector<TrialResult> read_trials_under(const fs::path& root) {
  std::vector<TrialResult> out;
  if (fs::is_regular_file(root)) {
    append_file(root, out);
  } else if (fs::is_directory(root)) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::recursive_directory_iterator(root))
      if (entry.is_regular_file() && entry.path().filename() == "trials.jsonl") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) append_file(f, out);
  } else {
    throw std::runtime_error(root.string() + ": no such file or folder");
  }
  if (out.empty()) throw std::runtime_error(root.string() + ": holds no trials (no trials.jsonl with a trial)");
  return out;
}

TrialDigest digest(const std::vector<TrialResult>& trials) {
  TrialDigest d;
  std::vector<double> first, best, near, near_yaw, near_along, near_across, taken_again, withdrawal_again,
      withdrawal_other;
  for (const TrialResult& t : trials) {
    ++d.trials;
    d.aborts += t.aborts;
    d.slots += t.slots;
    d.slots_filled += t.slots_filled;
    d.slots_filled_most += t.slots_filled_most;
    for (const std::string& cause : t.slots_lost) ++d.slots_lost[cause];
    const std::size_t lost = t.slots_lost.size();
    if (t.slots_lost_above_mm.size() == lost && t.slots_lost_aside_mm.size() == lost &&
        t.slots_lost_vz_mm_s.size() == lost && t.slots_lost_vxy_mm_s.size() == lost) {
      for (std::size_t i = 0; i < lost; ++i) {
        TrialDigest::Approach& a = d.slots_lost_approach[t.slots_lost[i]];
        a.above_mm.push_back(t.slots_lost_above_mm[i]);
        a.aside_mm.push_back(t.slots_lost_aside_mm[i]);
        a.vz_mm_s.push_back(t.slots_lost_vz_mm_s[i]);
        a.vxy_mm_s.push_back(t.slots_lost_vxy_mm_s[i]);
      }
    }
    if (t.success) {
      ++d.successes;
      d.success_errors_mm.push_back(t.error_mm);
    } else {
      ++d.failures[t.failure_class];
      if (t.failure_class == 'C' || t.failure_class == 'E') ++d.carried_and_set_down;
    }
    if (t.first_press_lateral_mm) first.push_back(*t.first_press_lateral_mm);
    if (t.best_press_lateral_mm) best.push_back(*t.best_press_lateral_mm);
    for (std::size_t i = 0; i < t.set_down_lateral_mm.size(); ++i) {
      const double x = t.set_down_lateral_mm[i];
      // Trials written before the yaw was recorded have none: such a set-down
      // is near or not, and never close.
      const bool has_yaw = i < t.set_down_yaw_deg.size();
      const double yaw = has_yaw ? t.set_down_yaw_deg[i] : 0.0;
      ++d.set_downs;
      if (x < kNearSetDownMm) {
        near.push_back(x);
        if (has_yaw) near_yaw.push_back(yaw);
        if (i < t.set_down_along_pad_mm.size() && i < t.set_down_across_pad_mm.size()) {
          near_along.push_back(std::fabs(t.set_down_along_pad_mm[i]));
          near_across.push_back(std::fabs(t.set_down_across_pad_mm[i]));
        }
      }
      if (x < kCloseSetDownMm && has_yaw && yaw < kCloseSetDownDeg) ++d.close_set_downs;
    }
    if (t.set_down_taken_again_s.size() == t.set_down_lateral_mm.size()) {
      d.set_downs_checked_taken_again += static_cast<int>(t.set_down_taken_again_s.size());
      for (const double s : t.set_down_taken_again_s)
        if (s >= 0) ++d.set_downs_taken_again, taken_again.push_back(s);
    }
    const std::size_t n = t.set_down_lateral_mm.size();
    if (t.set_down_withdrawal_mm.size() == n && t.set_down_suck_again_s.size() == n &&
        t.set_down_taken_again_s.size() == n) {
      for (std::size_t i = 0; i < n; ++i) {
        if (t.set_down_withdrawal_mm[i] < 0) continue;  // the trial ended within the second
        const bool sucked_again = t.set_down_suck_again_s[i] >= 0;
        ++d.set_downs_checked_after_let_go;
        d.set_downs_sucked_again += sucked_again;
        if (t.set_down_lateral_mm[i] < kNearSetDownMm) {
          ++d.near_set_downs_checked_after_let_go;
          d.near_set_downs_sucked_again += sucked_again;
        }
        (t.set_down_taken_again_s[i] >= 0 ? withdrawal_again : withdrawal_other).push_back(t.set_down_withdrawal_mm[i]);
      }
    }
  }
  d.near_set_downs = static_cast<int>(near.size());
  d.first_press_median_mm = median(std::move(first));
  d.best_press_median_mm = median(std::move(best));
  d.near_set_down_median_mm = median(std::move(near));
  d.near_set_down_yaw_median_deg = median(std::move(near_yaw));
  d.near_set_down_along_pad_median_mm = median(std::move(near_along));
  d.near_set_down_across_pad_median_mm = median(std::move(near_across));
  d.taken_again_median_s = median(std::move(taken_again));
  d.withdrawal_taken_again_median_mm = median(std::move(withdrawal_again));
  d.withdrawal_other_median_mm = median(std::move(withdrawal_other));
  return d;
}

RunDigest digest_run(const std::string& name, const std::vector<TrialResult>& trials) {
  RunDigest r;
  r.name = name;
  std::map<std::string, std::vector<TrialResult>> by_task;
  for (const TrialResult& t : trials) by_task[t.task].push_back(t);
  for (const auto& [task, ts] : by_task) r.by_task[task] = digest(ts);
  r.all = digest(trials);
  return r;
}

std::vector<CountComparison> compare_counts(const RunDigest& a, const RunDigest& b) {
  const int na = a.all.trials, nb = b.all.trials;
  std::vector<CountComparison> out;
  auto add_out_of = [&](const std::string& what, int ca, int of_a, int cb, int of_b) {
    out.push_back({what, ca, of_a, cb, of_b, fisher_exact_two_sided(ca, of_a, cb, of_b)});
  };
  auto add = [&](const std::string& what, int ca, int cb) { add_out_of(what, ca, na, cb, nb); };
  add("success", a.all.successes, b.all.successes);
  auto count = [](const TrialDigest& d, char c) {
    const auto it = d.failures.find(c);
    return it == d.failures.end() ? 0 : it->second;
  };
  for (const char* c = kFailureClasses; *c; ++c)
    if (count(a.all, *c) + count(b.all, *c) > 0) add(std::string(1, *c), count(a.all, *c), count(b.all, *c));
  add("C+E", a.all.carried_and_set_down, b.all.carried_and_set_down);
  if (a.all.set_downs + b.all.set_downs > 0)
    add_out_of("close set-downs", a.all.close_set_downs, a.all.set_downs, b.all.close_set_downs, b.all.set_downs);
  // Only where both runs recorded it: an older run's none is not a count of 0.
  auto add_where_both_recorded = [&](const std::string& what, int ca, int of_a, int cb, int of_b) {
    if (of_a > 0 && of_b > 0 && ca + cb > 0) add_out_of(what, ca, of_a, cb, of_b);
  };
  const TrialDigest &all_a = a.all, &all_b = b.all;
  add_where_both_recorded("set-downs taken again", all_a.set_downs_taken_again, all_a.set_downs_checked_taken_again,
                          all_b.set_downs_taken_again, all_b.set_downs_checked_taken_again);
  const std::string within = " within " + fixed(tasks::kAfterLetGoS, 0) + " s";
  add_where_both_recorded("set-downs sucked again" + within, all_a.set_downs_sucked_again,
                          all_a.set_downs_checked_after_let_go, all_b.set_downs_sucked_again,
                          all_b.set_downs_checked_after_let_go);
  add_where_both_recorded("near set-downs sucked again" + within, all_a.near_set_downs_sucked_again,
                          all_a.near_set_downs_checked_after_let_go, all_b.near_set_downs_sucked_again,
                          all_b.near_set_downs_checked_after_let_go);
  // Only over the tasks both runs recorded slots for: a P1 slot fills far more
  // often than a P4 one, so pooling one run's P1 with the other's none would
  // compare the task mixes, not the runs.
  int slots_a = 0, filled_a = 0, slots_b = 0, filled_b = 0;
  for (const auto& [task, da] : a.by_task) {
    const auto db = b.by_task.find(task);
    if (db == b.by_task.end() || da.slots == 0 || db->second.slots == 0) continue;
    slots_a += da.slots, filled_a += da.slots_filled;
    slots_b += db->second.slots, filled_b += db->second.slots_filled;
  }
  if (slots_a > 0) add_out_of("slots filled", filled_a, slots_a, filled_b, slots_b);
  return out;
}

std::string comparison_markdown(const std::vector<RunDigest>& runs) {
  std::ostringstream md;
  for (const RunDigest& r : runs) {
    md << "### " << r.name << "\n\n"
       << "| task | success | failures | carried and set down (C + E) | first press (median, mm) | "
          "best press (median, mm) | set-downs within "
       << static_cast<int>(kNearSetDownMm) << " mm: median miss (mm), yaw off the slot's (deg) | within "
       << static_cast<int>(kCloseSetDownMm) << " mm and " << static_cast<int>(kCloseSetDownDeg)
       << " deg | slots filled: settled, most at once (of) | aborts a trial |\n"
       << "|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& [task, d] : r.by_task) digest_row(md, task, d);
    if (r.by_task.size() > 1) digest_row(md, "all", r.all);
    md << "\n";
    {
      std::string along;
      for (const auto& [task, d] : r.by_task)
        if (d.near_set_down_along_pad_median_mm && d.near_set_down_across_pad_median_mm)
          along += (along.empty() ? " " : "; ") + task + " " + fixed(d.near_set_down_along_pad_median_mm, 1) +
                   " and " + fixed(d.near_set_down_across_pad_median_mm, 1) + " mm";
      if (!along.empty())
        md << "Set-downs within " << static_cast<int>(kNearSetDownMm)
           << " mm in the pad's frame (tasks::SetDownGeometry::along_pad_mm, across_pad_mm), the median miss along "
              "the pad's long side and across it:"
           << along << ".\n\n";
    }
    if (!r.all.slots_lost.empty()) {
      md << "Slots lost, by what took the block out (tasks::slot_losses):";
      const char* sep = " ";
      for (const auto& [cause, n] : r.all.slots_lost) md << sep << cause << " " << n, sep = ", ";
      md << ".\n\n";
    }
    if (r.all.set_downs_taken_again > 0)
      md << "Set-downs the cup took again where the block lay (tasks::SetDownGeometry::taken_again_s): "
         << r.all.set_downs_taken_again << " of " << r.all.set_downs_checked_taken_again << ", a median "
         << fixed(r.all.taken_again_median_s, 1) << " s after the let-go.\n\n";
    if (r.all.set_downs_checked_after_let_go > 0) {
      md << "In the second after the let-go (tasks::SetDownGeometry::withdrawal_mm, suck_again_s) suction came back on "
         << r.all.set_downs_sucked_again << " of " << r.all.set_downs_checked_after_let_go << " set-downs ("
         << r.all.near_set_downs_sucked_again << " of the " << r.all.near_set_downs_checked_after_let_go
         << " within " << static_cast<int>(kNearSetDownMm) << " mm of a slot); before it the lip rose a median";
      const char* sep = " ";
      if (r.all.withdrawal_taken_again_median_mm)
        md << sep << fixed(r.all.withdrawal_taken_again_median_mm, 1) << " mm after those taken again", sep = ", ";
      if (r.all.withdrawal_other_median_mm)
        md << sep << fixed(r.all.withdrawal_other_median_mm, 1) << " mm after the others";
      md << ".\n\n";
    }
    // Where the carried block or the empty cup met the block it took out: the
    // two causes that are the arm's doing.
    for (const char* cause : {"held_block", "cup"}) {
      const auto it = r.all.slots_lost_approach.find(cause);
      if (it == r.all.slots_lost_approach.end() || it->second.above_mm.empty()) continue;
      const TrialDigest::Approach& a = it->second;
      md << "How " << (std::string(cause) == "cup" ? "the empty cup's lip" : "the carried block's centre")
         << " came at the block it took out (" << a.above_mm.size() << (a.above_mm.size() == 1 ? " loss" : " losses")
         << "; median (quartiles), at its nearest): " << median_and_quartiles(a.above_mm) << " mm above its centre, "
         << median_and_quartiles(a.aside_mm) << " mm aside; moving " << median_and_quartiles(a.vz_mm_s)
         << " mm/s vertically, " << median_and_quartiles(a.vxy_mm_s) << " mm/s horizontally.\n\n";
    }
  }
  for (std::size_t i = 1; i < runs.size(); ++i) {
    md << "### " << runs[i].name << " against " << runs[0].name << " (two-sided Fisher exact test)\n\n"
       << "| count | " << runs[0].name << " | " << runs[i].name << " | p |\n|---|---|---|---|\n";
    for (const auto& c : compare_counts(runs[0], runs[i]))
      md << "| " << c.what << " | " << c.count_a << "/" << c.out_of_a << " | " << c.count_b << "/" << c.out_of_b
         << " | " << p_value(c.fisher_p) << " |\n";
    md << "\n";
  }
  return md.str();
}

}  // namespace clap::eval
