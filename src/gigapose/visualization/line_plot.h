#pragma once

// Line charts as images (OpenCV drawing; no plotting library needed): training curves (train/
// training_plot.h) and evaluation curves such as accuracy against mask IoU.
//
//   PlotSeries loss{"loss", steps, values};
//   LinePlotOptions options;
//   options.title = "training loss";
//   cv::Mat panel = DrawLinePlot({loss}, options);        // RGB CV_8UC3, options.width x options.height
//   WriteImageRgb(path, StackPanels({panel, other}, 2));  // image/image_io.h

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace gigapose {

struct PlotSeries {
  std::string name;           // legend entry
  std::vector<double> x, y;   // same length; non-finite y values are skipped
  bool markers = false;       // draw a dot at every point (for sparse series such as validation)
};

struct LinePlotOptions {
  std::string title, x_label, y_label;
  int width = 640, height = 400;      // pixels
  bool log_y = false;                 // logarithmic y axis (values <= 0 skipped)
  std::optional<double> y_min, y_max; // fixed y range (default: the data's range with a margin)
  void Check() const;
};

// One chart: axes with ticks, grid, one coloured line per series, legend. Throws if a series' x and y
// lengths differ. Series without a finite point are listed in the legend only.
cv::Mat DrawLinePlot(const std::vector<PlotSeries>& series, const LinePlotOptions& options);

// Panels (same size, RGB) laid out row-major on a grid `columns` wide (white where a row is short).
cv::Mat StackPanels(const std::vector<cv::Mat>& panels, int columns);

// Moving average over a window of `window` points (centred, shrinking at the ends).
std::vector<double> MovingAverage(const std::vector<double>& values, int window);

}  // namespace gigapose
