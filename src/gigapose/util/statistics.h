#pragma once

// Summary statistics of measured values (errors, timings) for reports and tests.

#include <vector>

namespace gigapose {

// The median (mean of the two middle values for an even count); NaN for no values, so that an empty
// measurement shows as "nan" in a report instead of a plausible 0.
double Median(std::vector<double> values);

}  // namespace gigapose
