#pragma once

// The picture of a training run (torch-free): <run>/plot.png from <run>/log.csv and <run>/val.csv
// (trainer.h), four panels:
//   1. losses against step (total, InfoNCE, scale, in-plane; moving average over 10 logged points, log y);
//   2. validation top-1 retrieval accuracy at 20 and 40 degrees;
//   3. validation median viewpoint and in-plane errors (degrees);
//   4. validation median scale error (%) and the batch in-plane error of training (degrees, smoothed).
// The trainer rewrites it after every validation and at the end; `gigapose train --plot-only --out RUN`
// draws it for any run directory.

#include <string>

namespace gigapose {

// Writes `out_png` (default <run_dir>/plot.png); throws naming the file if log.csv is missing or malformed.
// val.csv is optional (panels 2-4 stay empty without it).
void WriteTrainingPlot(const std::string& run_dir, const std::string& out_png = "");

}  // namespace gigapose
