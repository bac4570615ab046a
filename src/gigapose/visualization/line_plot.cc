#include "gigapose/visualization/line_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

// Tab10-like colours (RGB).
const cv::Scalar kColors[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44}, {214, 39, 40}, {148, 103, 189},
                              {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};

// "Nice" tick step for a range spanning `span` with about `count` ticks.
double NiceStep(double span, int count) {
  const double raw = span / std::max(1, count);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (m * magnitude >= raw) return m * magnitude;
  }
  return 10 * magnitude;
}

std::string FormatTick(double v) {
  char buffer[32];
  if (v != 0 && (std::abs(v) >= 1e5 || std::abs(v) < 1e-3)) {
    std::snprintf(buffer, sizeof(buffer), "%.0e", v);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%.4g", v);
  }
  return buffer;
}

void PutText(cv::Mat& image, const std::string& text, cv::Point origin, double scale, const cv::Scalar& color,
             int thickness = 1) {
  cv::putText(image, text, origin, cv::FONT_HERSHEY_SIMPLEX, scale, color, thickness, cv::LINE_AA);
}

// `label` centred under the plot `area` on the image's last text line, moved left (to the image's edge at most)
// when it would run off the right edge.
void PutXLabel(cv::Mat& image, const std::string& label, const cv::Rect& area, const cv::Scalar& color) {
  int baseline = 0;
  const int width = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &baseline).width;
  const int x = std::min(area.x + (area.width - width) / 2, image.cols - width - 4);
  PutText(image, label, {std::max(2, x), image.rows - 8}, 0.45, color);
}

}  // namespace

void LinePlotOptions::Check() const {
  GP_CHECK(width >= 200 && height >= 150) << "LinePlotOptions: size " << width << "x" << height
                                          << " is too small (min 200x150)";
  GP_CHECK(!(y_min && y_max) || *y_min < *y_max) << "LinePlotOptions: y_min " << *y_min << " >= y_max " << *y_max;
  GP_CHECK(!(log_y && y_min) || *y_min > 0) << "LinePlotOptions: log_y needs y_min > 0, got " << *y_min;
}

// The y label is a vertical strip at x 2-19; the tick labels start right of it (they were drawn at x 5 and the
// strip covered their first digits).
constexpr int kTickLabelX = 22;

cv::Mat DrawLinePlot(const std::vector<PlotSeries>& series, const LinePlotOptions& options) {
  options.Check();
  auto transform_y = [&](double y) { return options.log_y ? std::log10(y) : y; };
  auto usable = [&](double y) { return std::isfinite(y) && (!options.log_y || y > 0); };
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const PlotSeries& s : series) {
    GP_CHECK(s.x.size() == s.y.size()) << "DrawLinePlot: series '" << s.name << "' has " << s.x.size()
                                       << " x values and " << s.y.size() << " y values";
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!usable(s.y[i]) || !std::isfinite(s.x[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, transform_y(s.y[i]));
      y1 = std::max(y1, transform_y(s.y[i]));
    }
  }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y0 -= 0.5, y1 += 0.5;
  const double margin = 0.05 * (y1 - y0);
  y0 -= margin;
  y1 += margin;
  if (options.y_min) y0 = transform_y(*options.y_min);
  if (options.y_max) y1 = transform_y(*options.y_max);

  cv::Mat image(options.height, options.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 15, top = 30, bottom = 45;
  const cv::Rect area(left, top, options.width - left - right, options.height - top - bottom);
  auto px = [&](double x) { return area.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * area.width)); };
  auto py = [&](double y) {
    return area.y + area.height - static_cast<int>(std::lround((y - y0) / (y1 - y0) * area.height));
  };
  const cv::Scalar grid(225, 225, 225), axis(60, 60, 60), text(30, 30, 30);

  // Grid and ticks.
  const double xs = NiceStep(x1 - x0, 6);
  for (double x = std::ceil(x0 / xs) * xs; x <= x1 + 1e-9 * xs; x += xs) {
    cv::line(image, {px(x), area.y}, {px(x), area.y + area.height}, grid, 1);
    PutText(image, FormatTick(x), {px(x) - 12, area.y + area.height + 16}, 0.4, text);
  }
  if (options.log_y) {
    for (double e = std::floor(y0); e <= std::ceil(y1); e += 1) {
      if (e < y0 - 1e-9 || e > y1 + 1e-9) continue;
      cv::line(image, {area.x, py(e)}, {area.x + area.width, py(e)}, grid, 1);
      PutText(image, FormatTick(std::pow(10.0, e)), {kTickLabelX, py(e) + 4}, 0.4, text);
    }
  } else {
    const double ys = NiceStep(y1 - y0, 5);
    for (double y = std::ceil(y0 / ys) * ys; y <= y1 + 1e-9 * ys; y += ys) {
      cv::line(image, {area.x, py(y)}, {area.x + area.width, py(y)}, grid, 1);
      PutText(image, FormatTick(std::abs(y) < 1e-12 * ys ? 0.0 : y), {kTickLabelX, py(y) + 4}, 0.4, text);
    }
  }
  cv::rectangle(image, area, axis, 1);

  // Series (clipped to the plot area), then the legend on a white box over them.
  cv::Mat plot = image(area);
  for (size_t k = 0; k < series.size(); ++k) {
    const cv::Scalar& color = kColors[k % (sizeof(kColors) / sizeof(kColors[0]))];
    std::vector<cv::Point> points;
    for (size_t i = 0; i < series[k].x.size(); ++i) {
      if (!usable(series[k].y[i]) || !std::isfinite(series[k].x[i])) continue;
      points.emplace_back(px(series[k].x[i]) - area.x, py(transform_y(series[k].y[i])) - area.y);
    }
    if (points.size() >= 2) cv::polylines(plot, points, false, color, 2, cv::LINE_AA);
    if (series[k].markers || points.size() == 1) {
      for (const cv::Point& p : points) cv::circle(plot, p, 3, color, cv::FILLED, cv::LINE_AA);
    }
  }
  int legend_width = 0;
  for (const PlotSeries& s : series) {
    int baseline = 0;
    legend_width = std::max(legend_width, cv::getTextSize(s.name, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &baseline).width);
  }
  if (!series.empty()) {
    const cv::Rect box(area.x + 4, area.y + 3, std::min(area.width - 8, legend_width + 36),
                       16 * static_cast<int>(series.size()) + 4);
    cv::rectangle(image, box, cv::Scalar(255, 255, 255), cv::FILLED);
    cv::rectangle(image, box, grid, 1);
  }
  for (size_t k = 0; k < series.size(); ++k) {
    const cv::Scalar& color = kColors[k % (sizeof(kColors) / sizeof(kColors[0]))];
    const int ly = area.y + 14 + 16 * static_cast<int>(k);
    cv::line(image, {area.x + 8, ly - 4}, {area.x + 28, ly - 4}, color, 2);
    PutText(image, series[k].name, {area.x + 33, ly}, 0.4, text);
  }

  PutText(image, options.title, {left, 20}, 0.55, text, 1);
  PutXLabel(image, options.x_label, area, text);
  if (!options.y_label.empty()) {
    // Vertical label: draw horizontally on a strip and rotate.
    cv::Mat strip(18, area.height, CV_8UC3, cv::Scalar(255, 255, 255));
    PutText(strip, options.y_label, {4, 13}, 0.42, text);
    cv::Mat rotated;
    cv::rotate(strip, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    rotated.copyTo(image(cv::Rect(left - 68 + 0, area.y, 18, area.height)));
  }
  return image;
}

cv::Mat StackPanels(const std::vector<cv::Mat>& panels, int columns) {
  GP_CHECK(!panels.empty()) << "StackPanels: no panels";
  GP_CHECK(columns >= 1) << "StackPanels: columns must be >= 1, got " << columns;
  const cv::Size size = panels[0].size();
  for (const cv::Mat& p : panels) {
    GP_CHECK(p.size() == size && p.type() == CV_8UC3) << "StackPanels: panels must all be " << size.width << "x"
                                                       << size.height << " CV_8UC3";
  }
  const int cols = std::min<int>(columns, static_cast<int>(panels.size()));
  const int rows = (static_cast<int>(panels.size()) + cols - 1) / cols;
  cv::Mat out(rows * size.height, cols * size.width, CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < panels.size(); ++i) {
    const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
    panels[i].copyTo(out(cv::Rect(c * size.width, r * size.height, size.width, size.height)));
  }
  return out;
}

std::vector<double> MovingAverage(const std::vector<double>& values, int window) {
  GP_CHECK(window >= 1) << "MovingAverage: window must be >= 1, got " << window;
  std::vector<double> out(values.size());
  const int n = static_cast<int>(values.size()), half = window / 2;
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - half), b = std::min(n - 1, i + half);
    double sum = 0;
    int count = 0;
    for (int j = a; j <= b; ++j) {
      if (std::isfinite(values[j])) sum += values[j], ++count;
    }
    out[i] = count ? sum / count : std::numeric_limits<double>::quiet_NaN();
  }
  return out;
}

}  // namespace gigapose
