#include "gigapose/pipeline/angle_search.h"

#include <algorithm>
#include <cstdlib>
#include <numeric>

#include "gigapose/util/check.h"

namespace gigapose {

std::vector<int> SelectAngleSearchPeaks(const std::vector<float>& score, int peaks) {
  const int n = static_cast<int>(score.size());
  GP_CHECK(n > 0) << "the angle search has no scores";
  GP_CHECK(peaks >= 1) << "the angle search needs at least one peak, got " << peaks;
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return score[a] > score[b]; });
  std::vector<int> taken;
  for (int k : order) {
    if (static_cast<int>(taken.size()) == peaks) break;
    const bool near = std::any_of(taken.begin(), taken.end(), [&](int t) {
      const int d = std::abs(k - t);
      return std::min(d, n - d) <= 1;
    });
    if (!near) taken.push_back(k);
  }
  return taken;
}

}  // namespace gigapose
