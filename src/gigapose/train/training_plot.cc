#include "gigapose/train/training_plot.h"

#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "gigapose/image/image_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/visualization/line_plot.h"

namespace gigapose {
namespace {

// A CSV with a header line: column name -> values.
std::map<std::string, std::vector<double>> ReadCsvColumns(const std::string& path) {
  std::ifstream in(path);
  GP_CHECK(in.good()) << "cannot read '" << path << "'";
  std::string line;
  GP_CHECK(static_cast<bool>(std::getline(in, line))) << "'" << path << "' is empty (no header line)";
  std::vector<std::string> names;
  {
    std::stringstream header(line);
    std::string name;
    while (std::getline(header, name, ',')) names.push_back(name);
  }
  std::map<std::string, std::vector<double>> columns;
  int line_number = 1;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty()) continue;
    std::stringstream row(line);
    std::string cell;
    std::vector<double> values;
    while (std::getline(row, cell, ',')) {
      try {
        values.push_back(std::stod(cell));
      } catch (const std::exception&) {
        GP_THROW() << path << ":" << line_number << ": '" << cell << "' is not a number";
      }
    }
    if (values.size() != names.size()) break;  // a line cut by an interrupted run: stop there
    for (size_t i = 0; i < names.size(); ++i) columns[names[i]].push_back(values[i]);
  }
  return columns;
}

std::vector<double> Column(const std::map<std::string, std::vector<double>>& columns, const std::string& name,
                           const std::string& path) {
  const auto it = columns.find(name);
  GP_CHECK(it != columns.end()) << "'" << path << "' has no column '" << name << "'";
  return it->second;
}

std::vector<double> Scaled(std::vector<double> v, double factor) {
  for (double& x : v) x *= factor;
  return v;
}

}  // namespace

void WriteTrainingPlot(const std::string& run_dir, const std::string& out_png) {
  const std::string log_path = JoinPaths(run_dir, "log.csv"), val_path = JoinPaths(run_dir, "val.csv");
  const auto log = ReadCsvColumns(log_path);
  const std::vector<double> step = Column(log, "step", log_path);
  const int window = 10;
  LinePlotOptions losses;
  losses.title = "training losses (moving average of " + std::to_string(window) + " logged steps)";
  losses.x_label = "step";
  losses.log_y = true;
  std::vector<PlotSeries> loss_series;
  for (const char* name : {"loss", "infonce", "scale", "inplane"}) {
    loss_series.push_back({name, step, MovingAverage(Column(log, name, log_path), window)});
  }
  std::vector<cv::Mat> panels = {DrawLinePlot(loss_series, losses)};

  std::map<std::string, std::vector<double>> val;
  if (FileExists(val_path)) val = ReadCsvColumns(val_path);
  const std::vector<double> val_step = val.empty() ? std::vector<double>{} : Column(val, "step", val_path);
  auto val_column = [&](const std::string& name, double factor) {
    return val.empty() ? std::vector<double>{} : Scaled(Column(val, name, val_path), factor);
  };
  LinePlotOptions accuracy;
  accuracy.title = "validation: top-1 retrieval accuracy (%)";
  accuracy.x_label = "step";
  accuracy.y_min = 0;
  accuracy.y_max = 100;
  panels.push_back(DrawLinePlot({{"< 20 deg", val_step, val_column("acc_20deg", 100), true},
                                 {"< 40 deg", val_step, val_column("acc_40deg", 100), true}},
                                accuracy));
  LinePlotOptions errors;
  errors.title = "validation: median errors (deg)";
  errors.x_label = "step";
  errors.y_min = 0;
  panels.push_back(DrawLinePlot({{"viewpoint (top-1 template)", val_step, val_column("median_viewpoint_error_deg", 1), true},
                                 {"in-plane (F_ist)", val_step, val_column("median_inplane_error_deg", 1), true}},
                                errors));
  LinePlotOptions other;
  other.title = "scale error (%) and training in-plane error (deg)";
  other.x_label = "step";
  other.y_min = 0;
  std::vector<PlotSeries> other_series = {
      {"validation median scale error (%)", val_step, val_column("median_scale_error", 100), true},
      {"training batch in-plane error (deg)", step, MovingAverage(Column(log, "inplane_error_deg", log_path), window)}};
  if (log.count("inplane_norm")) {  // logs written before the column existed have none
    other_series.push_back({"raw in-plane output length x 100 (141 = saturated)", step,
                            MovingAverage(Scaled(Column(log, "inplane_norm", log_path), 100), window)});
  }
  panels.push_back(DrawLinePlot(other_series, other));
  WriteImageRgb(out_png.empty() ? JoinPaths(run_dir, "plot.png") : out_png, StackPanels(panels, 2));
}

}  // namespace gigapose
