#pragma once

// The choice of the angle search's query crops (PoseEstimatorOptions::angle_search, not in the reference) from
// its scores per in-plane step.

#include <vector>

namespace gigapose {

// score[k] (k = 0 .. n - 1): how well the query matches the templates rotated by k * 360 / n degrees (the best
// rotated template's score). Returns the `peaks` best steps, best first (fewer when n is small): a step next to
// one already taken (one step either side, cyclic) is part of its peak and skipped. Ties go to the lower step.
// Throws when score is empty or peaks < 1.
std::vector<int> SelectAngleSearchPeaks(const std::vector<float>& score, int peaks);

// The in-plane angles (rad, [0, 2 pi)) of the query crops the search chooses, best first, from the scores of its
// index's entries (entry k * views + v: view v rotated by k * 360 / angles degrees; views = size / angles):
// each step scores as its best view, SelectAngleSearchPeaks picks `peaks` steps, and a query that looks like a
// template rotated by k steps is turned back by -k steps, (angles - k) * 360 / angles degrees. Throws when the
// size is not a positive multiple of `angles`.
std::vector<double> AngleSearchCropAngles(const std::vector<float>& entry_scores, int angles, int peaks);

}  // namespace gigapose
