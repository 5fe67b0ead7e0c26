#include "clap/eval/tables.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>
#include <tuple>

#include "paper_reference.h"

namespace clap::eval {

namespace {

std::string fmt(double v, int decimals = 2) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string sr_cell(const SettingSummary& s) {
  return s.trials ? fmt(100.0 * s.success_rate, 0) : "-";
}

std::string err_cell(const SettingSummary& s) {
  if (!s.trials) return "-";
  if (!s.error_mm_mean) return "N/A";
  return fmt(*s.error_mm_mean) + " ± " + fmt(*s.error_mm_std);
}

using Key = std::tuple<std::string, std::string, std::string, std::string>;  // regime, method, colours, task

std::map<Key, std::vector<TrialResult>> group(const std::vector<TrialResult>& trials) {
  std::map<Key, std::vector<TrialResult>> g;
  for (const auto& t : trials) g[{t.regime, t.method, t.colours, t.task}].push_back(t);
  return g;
}

const std::vector<std::string> kTasks = {"P1", "P2", "P4"};

// Average SR in percent over the tasks that were run.
std::string avg_cell(const std::vector<SettingSummary>& per_task, double* value = nullptr) {
  double sum = 0;
  int n = 0;
  for (const auto& s : per_task)
    if (s.trials) sum += 100.0 * s.success_rate, ++n;
  if (!n) return "-";
  if (value) *value = sum / n;
  return fmt(sum / n);
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  return out;
}

std::string latex_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '%' || c == '&' || c == '_' || c == '#') out += '\\';
    out += c;
  }
  // "±" is UTF-8; LaTeX wants $\pm$.
  std::string::size_type pos;
  while ((pos = out.find("±")) != std::string::npos) out.replace(pos, std::string("±").size(), "$\\pm$");
  while ((pos = out.find("Δ")) != std::string::npos) out.replace(pos, std::string("Δ").size(), "$\\Delta$");
  return out;
}

}  // namespace

const std::vector<std::string>& table2_variants() {
  static const std::vector<std::string> v = {"full",        "no-interrupt", "no-fusion",
                                             "no-feedback", "no-patches",   "no-all"};
  return v;
}

Table build_table1(const std::vector<TrialResult>& trials) {
  Table t;
  t.title = "Table I: hierarchical stacking tasks (SR %, Err mm mean ± std over successes)";
  t.header = {"Setting", "Method"};
  for (const char* c : {"mono", "poly"})
    for (const char* h : {"P1 SR", "P2 SR", "P2 Err", "P4 SR", "P4 Err", "Avg"})
      t.header.push_back(std::string(c) + " " + h);
  const auto g = group(trials);
  std::vector<std::pair<std::string, std::string>> rows;  // (regime, method), first-seen order
  for (const auto& tr : trials)
    if (std::find(rows.begin(), rows.end(), std::make_pair(tr.regime, tr.method)) == rows.end())
      rows.emplace_back(tr.regime, tr.method);
  std::stable_sort(rows.begin(), rows.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });  // single first
  for (const auto& [regime, method] : rows) {
    std::vector<std::string> row = {regime == "single" ? "single-task" : "multi-task", method};
    for (const char* c : {"mono", "poly"}) {
      std::vector<SettingSummary> per_task;
      for (const auto& task : kTasks) {
        auto it = g.find({regime, method, c, task});
        per_task.push_back(it == g.end() ? SettingSummary{} : summarise(it->second));
      }
      row.push_back(sr_cell(per_task[0]));
      row.push_back(sr_cell(per_task[1]));
      row.push_back(err_cell(per_task[1]));
      row.push_back(sr_cell(per_task[2]));
      row.push_back(err_cell(per_task[2]));
      row.push_back(avg_cell(per_task));
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

Table build_table2(const std::vector<TrialResult>& trials, const std::string& reference) {
  Table t;
  t.title = "Table II: component ablation (multi-task, monochromatic)";
  t.header = {"Variant", "P1 SR", "P2 SR", "P4 SR", "Avg", "Δ", "P2 Err", "P4 Err",
              "trials", "p (Fisher vs " + reference + ")"};
  std::map<std::string, std::vector<TrialResult>> by_variant;
  for (const auto& tr : trials)
    if (tr.regime == "multi" && tr.colours == "mono") by_variant[tr.method].push_back(tr);
  auto pooled = [&](const std::string& v, int* s, int* n) {
    *s = *n = 0;
    for (const auto& tr : by_variant[v]) *s += tr.success, ++*n;
  };
  double ref_avg = 0;
  bool have_ref = false;
  std::vector<std::string> order = table2_variants();
  for (const auto& [name, _] : by_variant)
    if (std::find(order.begin(), order.end(), name) == order.end()) order.push_back(name);
  for (const auto& v : order) {
    if (!by_variant.count(v)) continue;
    std::vector<SettingSummary> per_task;
    for (const auto& task : kTasks) {
      std::vector<TrialResult> sel;
      for (const auto& tr : by_variant[v])
        if (tr.task == task) sel.push_back(tr);
      per_task.push_back(summarise(sel));
    }
    double avg = 0;
    const std::string avg_s = avg_cell(per_task, &avg);
    if (v == reference) ref_avg = avg, have_ref = true;
    int s, n, rs, rn;
    pooled(v, &s, &n);
    pooled(reference, &rs, &rn);
    std::string p = "-";
    if (v != reference && rn > 0 && n > 0) p = fmt(fisher_exact_two_sided(rs, rn, s, n), 3);
    auto err_mean = [](const SettingSummary& x) {
      return !x.trials ? std::string("-") : x.error_mm_mean ? fmt(*x.error_mm_mean) : "N/A";
    };
    t.rows.push_back({v, sr_cell(per_task[0]), sr_cell(per_task[1]), sr_cell(per_task[2]), avg_s,
                      have_ref ? fmt(avg - ref_avg) : "-", err_mean(per_task[1]),
                      err_mean(per_task[2]), std::to_string(n), p});
  }
  return t;
}

Table paper_table1() {
  Table t;
  t.title = "Paper, Table I (real Unitree Z1)";
  t.header = {"Setting", "Method", "colours", "P1 SR", "P2 SR", "P2 Err", "P4 SR", "P4 Err", "Avg"};
  std::stringstream ss(paper_tables_csv());
  std::string line;
  std::getline(ss, line);  // header
  while (std::getline(ss, line)) {
    auto c = split_csv_line(line);
    if (c.size() < 12 || c[0] != "I") continue;
    auto err = [](const std::string& m, const std::string& s) {
      return m == "NA" ? std::string("N/A") : m + " ± " + s;
    };
    t.rows.push_back({c[1] == "single" ? "single-task" : "multi-task", c[3], c[2], c[4], c[5],
                      err(c[6], c[7]), c[8], err(c[9], c[10]), c[11]});
  }
  return t;
}

Table paper_table2() {
  Table t;
  t.title = "Paper, Table II (real Unitree Z1, multi-task, monochromatic)";
  t.header = {"Variant", "P1 SR", "P2 SR", "P4 SR", "Avg", "Δ", "P2 Err", "P4 Err"};
  std::stringstream ss(paper_tables_csv());
  std::string line;
  std::getline(ss, line);
  double ref = 0;
  while (std::getline(ss, line)) {
    auto c = split_csv_line(line);
    if (c.size() < 12 || c[0] != "II") continue;
    // Δ from the unrounded mean of the three rates (the paper prints -13.33,
    // not the -13.34 that the rounded averages give).
    const double avg = (std::stod(c[4]) + std::stod(c[5]) + std::stod(c[8])) / 3.0;
    if (c[3] == "full") ref = avg;
    t.rows.push_back({c[3], c[4], c[5], c[8], c[11], fmt(avg - ref), c[6], c[9]});
  }
  return t;
}

std::string to_markdown(const Table& table) {
  std::ostringstream out;
  if (!table.title.empty()) out << "**" << table.title << "**\n\n";
  out << "|";
  for (const auto& h : table.header) out << " " << h << " |";
  out << "\n|";
  for (size_t i = 0; i < table.header.size(); ++i) out << (i < 2 ? " --- |" : " ---: |");
  out << "\n";
  for (const auto& row : table.rows) {
    out << "|";
    for (const auto& c : row) out << " " << c << " |";
    out << "\n";
  }
  return out.str();
}

std::string to_csv(const Table& table) {
  std::ostringstream out;
  auto quote = [](const std::string& s) {
    if (s.find_first_of(",\"") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += (c == '"') ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  };
  for (size_t i = 0; i < table.header.size(); ++i) out << (i ? "," : "") << quote(table.header[i]);
  out << "\n";
  for (const auto& row : table.rows) {
    for (size_t i = 0; i < row.size(); ++i) out << (i ? "," : "") << quote(row[i]);
    out << "\n";
  }
  return out.str();
}

std::string to_latex(const Table& table) {
  std::ostringstream out;
  out << "% " << table.title << "\n\\begin{tabular}{ll" << std::string(table.header.size() - 2, 'c')
      << "}\n\\toprule\n";
  for (size_t i = 0; i < table.header.size(); ++i)
    out << (i ? " & " : "") << latex_escape(table.header[i]);
  out << " \\\\\n\\midrule\n";
  for (const auto& row : table.rows) {
    for (size_t i = 0; i < row.size(); ++i) out << (i ? " & " : "") << latex_escape(row[i]);
    out << " \\\\\n";
  }
  out << "\\bottomrule\n\\end{tabular}\n";
  return out.str();
}

}  // namespace clap::eval
