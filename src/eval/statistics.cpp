#include "clap/eval/statistics.h"

#include <cmath>
#include <stdexcept>

namespace clap::eval {

SettingSummary summarise(const std::vector<TrialResult>& trials) {
  SettingSummary s;
  s.trials = static_cast<int>(trials.size());
  double sum = 0.0, sum_sq = 0.0;
  for (const TrialResult& t : trials) {
    s.aborts += t.aborts;
    if (t.success) {
      ++s.successes;
      sum += t.error_mm;
      sum_sq += t.error_mm * t.error_mm;
    } else {
      ++s.failures[t.failure_class];
    }
  }
  s.success_rate = s.trials > 0 ? double(s.successes) / s.trials : 0.0;
  // A tiny epsilon so that exactly 5 of 20 (25 %) still reports an error.
  if (s.successes > 0 && s.success_rate + 1e-12 >= kMinSuccessRateForError) {
    const double mean = sum / s.successes;
    s.error_mm_mean = mean;
    s.error_mm_std = std::sqrt(std::max(0.0, sum_sq / s.successes - mean * mean));
  }
  return s;
}

namespace {
// log of the hypergeometric probability of x successes in A given the margins.
double log_table_probability(int x, int n_a, int n_b, int k) {
  auto lchoose = [](int n, int r) {
    return std::lgamma(n + 1.0) - std::lgamma(r + 1.0) - std::lgamma(n - r + 1.0);
  };
  return lchoose(n_a, x) + lchoose(n_b, k - x) - lchoose(n_a + n_b, k);
}
}  // namespace

double fisher_exact_two_sided(int successes_a, int trials_a, int successes_b, int trials_b) {
  if (trials_a < 0 || trials_b < 0 || successes_a < 0 || successes_b < 0 ||
      successes_a > trials_a || successes_b > trials_b)
    throw std::invalid_argument("fisher_exact_two_sided: counts must satisfy 0 <= successes <= trials");
  const int k = successes_a + successes_b;
  const int lo = std::max(0, k - trials_b);
  const int hi = std::min(k, trials_a);
  const double observed = log_table_probability(successes_a, trials_a, trials_b, k);
  double p = 0.0;
  for (int x = lo; x <= hi; ++x) {
    const double lp = log_table_probability(x, trials_a, trials_b, k);
    // Relative tolerance, as R's fisher.test, so ties in probability count.
    if (lp <= observed + 1e-7) p += std::exp(lp);
  }
  return std::min(1.0, p);
}

}  // namespace clap::eval
