// Tables I and II in the paper's layout, from per-trial results, rendered as
// Markdown, CSV and LaTeX, with the paper's own figures available beside ours.
#pragma once

#include <string>
#include <vector>

#include "clap/eval/statistics.h"

namespace clap::eval {

struct Table {
  std::string title;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

std::string to_markdown(const Table& table);
std::string to_csv(const Table& table);
std::string to_latex(const Table& table);

// Table I: rows (regime, method); columns per colour setting P1 SR, P2 SR,
// P2 Err, P4 SR, P4 Err, Avg. Err as "mean ± std" or N/A below 25 % SR.
Table build_table1(const std::vector<TrialResult>& trials);

// Table II: multi-task monochromatic; one row per variant in the paper's
// order, Avg, Δ against `reference` (default "full"), Err P2/P4, and the
// two-sided Fisher exact p-value against the reference over pooled trials.
Table build_table2(const std::vector<TrialResult>& trials, const std::string& reference = "full");

// The paper's own Tables I and II (copied from the paper into the project).
Table paper_table1();
Table paper_table2();

// The variants of Table II in the paper's order.
const std::vector<std::string>& table2_variants();

}  // namespace clap::eval
