#pragma once
// Small descriptive statistics used by the analysis, the CLI reports and the benchmarks.
// All skip nothing: callers pass finite values. Empty input gives NaN.
#include <vector>

namespace tofgate {

double medianOf(std::vector<double> v);
/// Nearest-rank percentile, p in [0, 1].
double percentileOf(std::vector<double> v, double p);
double meanOf(const std::vector<double>& v);
/// Sample standard deviation (n - 1); NaN for fewer than 2 values.
double stddevOf(const std::vector<double>& v);

}  // namespace tofgate
