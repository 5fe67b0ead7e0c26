#include <gtest/gtest.h>

#include "clap/eval/statistics.h"
#include "clap/eval/tables.h"

namespace clap::eval {
namespace {

// Reference p-values computed independently from the hypergeometric
// distribution (and as R's fisher.test reports them).
TEST(Fisher, MatchesKnownValues) {
  EXPECT_NEAR(fisher_exact_two_sided(60, 60, 42, 60), 1.7023857793953297e-06, 1e-12);
  EXPECT_NEAR(fisher_exact_two_sided(3, 10, 7, 10), 0.1788954079975752, 1e-9);
  EXPECT_NEAR(fisher_exact_two_sided(1, 5, 4, 5), 0.20634920634920634, 1e-9);
  EXPECT_DOUBLE_EQ(fisher_exact_two_sided(5, 10, 5, 10), 1.0);
}

// The paper's Sec. IV-C: full (58/60) against no-patches (50/60) p = 0.03,
// against no-all (42/60) p < 0.001, against no-fusion (52/60) p = 0.09.
TEST(Fisher, ReproducesThePapersAblationPValues) {
  EXPECT_NEAR(fisher_exact_two_sided(58, 60, 50, 60), 0.03, 0.005);
  EXPECT_LT(fisher_exact_two_sided(58, 60, 42, 60), 0.001);
  EXPECT_NEAR(fisher_exact_two_sided(58, 60, 52, 60), 0.09, 0.01);
}

TEST(Fisher, IsSymmetricAndRejectsBadCounts) {
  EXPECT_DOUBLE_EQ(fisher_exact_two_sided(12, 20, 18, 20), fisher_exact_two_sided(18, 20, 12, 20));
  EXPECT_THROW(fisher_exact_two_sided(11, 10, 3, 10), std::invalid_argument);
}

TrialResult trial(bool ok, double err, char cls = '-') {
  TrialResult t;
  t.success = ok;
  t.error_mm = err;
  t.failure_class = ok ? '-' : cls;
  return t;
}

TEST(Summary, ErrorOverSuccessesOnly) {
  std::vector<TrialResult> ts = {trial(true, 8), trial(true, 12), trial(false, 99, 'N'),
                                 trial(false, 50, 'C')};
  const SettingSummary s = summarise(ts);
  EXPECT_EQ(s.successes, 2);
  EXPECT_DOUBLE_EQ(s.success_rate, 0.5);
  ASSERT_TRUE(s.error_mm_mean.has_value());
  EXPECT_DOUBLE_EQ(*s.error_mm_mean, 10.0);
  EXPECT_DOUBLE_EQ(*s.error_mm_std, 2.0);
  EXPECT_EQ(s.failures.at('N'), 1);
  EXPECT_EQ(s.failures.at('C'), 1);
}

TEST(Summary, NoErrorBelowTwentyFivePercent) {
  std::vector<TrialResult> ts(20, trial(false, 0, 'F'));
  for (int i = 0; i < 4; ++i) ts[i] = trial(true, 10);
  EXPECT_FALSE(summarise(ts).error_mm_mean.has_value());  // 20 %
  ts[4] = trial(true, 10);
  EXPECT_TRUE(summarise(ts).error_mm_mean.has_value());  // exactly 25 %
}

TEST(Tables, TableTwoDeltaAndPValueAgainstFull) {
  std::vector<TrialResult> ts;
  auto add = [&](const std::string& v, const std::string& task, int ok, int n) {
    for (int i = 0; i < n; ++i) {
      TrialResult t = trial(i < ok, 10.0, 'N');
      t.method = v, t.regime = "multi", t.colours = "mono", t.task = task;
      ts.push_back(t);
    }
  };
  for (const char* task : {"P1", "P2", "P4"}) add("full", task, 20, 20);
  add("no-all", "P1", 15, 20), add("no-all", "P2", 15, 20), add("no-all", "P4", 12, 20);
  const Table t2 = build_table2(ts);
  ASSERT_EQ(t2.rows.size(), 2u);
  EXPECT_EQ(t2.rows[0][0], "full");
  EXPECT_EQ(t2.rows[0][4], "100.00");
  EXPECT_EQ(t2.rows[1][4], "70.00");
  EXPECT_EQ(t2.rows[1][5], "-30.00");
  EXPECT_EQ(t2.rows[1][9], "0.000");  // 60/60 vs 42/60: p = 1.7e-6
  EXPECT_NE(to_markdown(t2).find("| no-all |"), std::string::npos);
  EXPECT_NE(to_latex(t2).find("\\toprule"), std::string::npos);
}

TEST(Tables, PaperTablesCarryThePublishedFigures) {
  const Table p1 = paper_table1();
  EXPECT_EQ(p1.rows.size(), 22u);
  const Table p2 = paper_table2();
  ASSERT_EQ(p2.rows.size(), 6u);
  EXPECT_EQ(p2.rows[0][4], "96.67");
  EXPECT_EQ(p2.rows[5][5], "-26.67");
  EXPECT_EQ(p2.rows[4][5], "-13.33");  // as printed in the paper
}

}  // namespace
}  // namespace clap::eval
