#include "gigapose/visualization/line_plot.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

int CountColor(const cv::Mat& image, const cv::Vec3b& color) {
  int n = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) n += image.at<cv::Vec3b>(y, x) == color;
  }
  return n;
}

TEST(LinePlot, DrawsEachSeriesInItsColourInsideTheAxes) {
  PlotSeries rising{"rising", {0, 1, 2, 3}, {0, 1, 2, 3}};
  PlotSeries falling{"falling", {0, 1, 2, 3}, {3, 2, 1, 0}};
  LinePlotOptions options;
  options.title = "test";
  const cv::Mat image = DrawLinePlot({rising, falling}, options);
  ASSERT_EQ(image.cols, options.width);
  ASSERT_EQ(image.rows, options.height);
  ASSERT_EQ(image.type(), CV_8UC3);
  // The first two palette colours (RGB) are present: line pixels at full colour.
  EXPECT_GT(CountColor(image, cv::Vec3b(31, 119, 180)), 100);
  EXPECT_GT(CountColor(image, cv::Vec3b(255, 127, 14)), 100);
  // The rising line goes from bottom-left to top-right of the plot area: its colour appears near both corners.
  const cv::Rect bottom_left(70, options.height - 45 - 40, 60, 40), top_right(options.width - 15 - 60, 30, 60, 40);
  EXPECT_GT(CountColor(image(bottom_left), cv::Vec3b(31, 119, 180)), 5);
  EXPECT_GT(CountColor(image(top_right), cv::Vec3b(31, 119, 180)), 5);
}

// The vertical y label occupies columns 2-19; the y tick labels must lie right of it, or it hides them.
TEST(LinePlot, TickLabelsLieRightOfTheYLabel) {
  PlotSeries s{"s", {0, 1, 2}, {100, 50, 0}};
  for (bool log_y : {false, true}) {
    LinePlotOptions options;
    options.log_y = log_y;
    if (log_y) s.y = {100, 10, 1};
    const cv::Mat image = DrawLinePlot({s}, options);  // no y label: only the tick labels are left of the axis
    int dark_under_strip = 0, dark_right_of_strip = 0;
    for (int y = 30; y < options.height - 45; ++y) {
      for (int x = 0; x < 70; ++x) {
        const cv::Vec3b& p = image.at<cv::Vec3b>(y, x);
        if (p[0] < 128 && p[1] < 128 && p[2] < 128) (x < 20 ? dark_under_strip : dark_right_of_strip)++;
      }
    }
    EXPECT_EQ(dark_under_strip, 0) << "log_y " << log_y;
    EXPECT_GT(dark_right_of_strip, 20) << "log_y " << log_y;
  }
}

// A long x label is moved left so that it ends inside the image: its ink spans its whole width (the label was
// placed 20 px left of the centre whatever its length, and a long one ran off the right edge).
TEST(LinePlot, LongXLabelStaysInsideTheImage) {
  PlotSeries s{"s", {0, 1}, {0, 1}};
  LinePlotOptions options;
  options.x_label = "in-plane angle about the ray, relative to the nearest template, in degrees (deg)";
  const cv::Mat image = DrawLinePlot({s}, options);
  int baseline = 0;
  const int width = cv::getTextSize(options.x_label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &baseline).width;
  int lo = image.cols, hi = -1;
  for (int y = options.height - 20; y < options.height - 2; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b& p = image.at<cv::Vec3b>(y, x);
      if (p[0] < 128 && p[1] < 128 && p[2] < 128) lo = std::min(lo, x), hi = std::max(hi, x);
    }
  }
  ASSERT_GE(hi, 0) << "no label drawn";
  EXPECT_LT(hi, image.cols - 1);
  EXPECT_NEAR(hi - lo + 1, width, 4);
}

TEST(LinePlot, SkipsNonFiniteAndNonPositiveLogValuesAndRejectsBadInput) {
  PlotSeries s{"s", {0, 1, 2}, {1, std::nan(""), -1}};
  LinePlotOptions log;
  log.log_y = true;
  EXPECT_NO_THROW(DrawLinePlot({s}, log));
  EXPECT_NO_THROW(DrawLinePlot({}, LinePlotOptions()));  // empty chart, no crash
  PlotSeries bad{"bad", {0, 1}, {1}};
  EXPECT_THROW(DrawLinePlot({bad}, LinePlotOptions()), gigapose::Error);
  LinePlotOptions tiny;
  tiny.width = 10;
  EXPECT_THROW(DrawLinePlot({s}, tiny), gigapose::Error);
  LinePlotOptions range;
  range.y_min = 1;
  range.y_max = 0;
  EXPECT_THROW(DrawLinePlot({s}, range), gigapose::Error);
}

TEST(LinePlot, StackPanelsLaysOutRowMajor) {
  const cv::Mat red(10, 20, CV_8UC3, cv::Scalar(255, 0, 0)), blue(10, 20, CV_8UC3, cv::Scalar(0, 0, 255));
  const cv::Mat grid = StackPanels({red, blue, red}, 2);
  ASSERT_EQ(grid.size(), cv::Size(40, 20));
  EXPECT_EQ(grid.at<cv::Vec3b>(5, 5), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(grid.at<cv::Vec3b>(5, 25), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(grid.at<cv::Vec3b>(15, 5), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(grid.at<cv::Vec3b>(15, 25), cv::Vec3b(255, 255, 255));  // short last row: white
  EXPECT_THROW(StackPanels({red, cv::Mat(5, 5, CV_8UC3)}, 2), gigapose::Error);
  EXPECT_THROW(StackPanels({}, 2), gigapose::Error);
}

TEST(LinePlot, MovingAverageIsCentredAndShrinksAtTheEnds) {
  const std::vector<double> v = MovingAverage({0, 3, 6, 9, 12}, 3);
  ASSERT_EQ(v.size(), 5u);
  EXPECT_DOUBLE_EQ(v[0], 1.5);
  EXPECT_DOUBLE_EQ(v[1], 3);
  EXPECT_DOUBLE_EQ(v[2], 6);
  EXPECT_DOUBLE_EQ(v[4], 10.5);
  EXPECT_THROW(MovingAverage({1}, 0), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
