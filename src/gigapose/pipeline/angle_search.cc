#include "gigapose/pipeline/angle_search.h"

#include <algorithm>
#include <cmath>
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

std::vector<double> AngleSearchCropAngles(const std::vector<float>& entry_scores, int angles, int peaks) {
  GP_CHECK(angles > 0 && !entry_scores.empty() && entry_scores.size() % angles == 0)
      << "the angle search has " << entry_scores.size() << " scores for " << angles << " angles";
  const int views = static_cast<int>(entry_scores.size()) / angles;
  std::vector<float> score(angles);
  for (int k = 0; k < angles; ++k) {
    score[k] = *std::max_element(entry_scores.begin() + k * views, entry_scores.begin() + (k + 1) * views);
  }
  std::vector<double> out;
  for (int k : SelectAngleSearchPeaks(score, peaks)) out.push_back(2.0 * M_PI * ((angles - k) % angles) / angles);
  return out;
}

}  // namespace gigapose
