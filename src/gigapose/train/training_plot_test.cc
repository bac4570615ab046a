#include "gigapose/train/training_plot.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

const char kLogHeader[] =
    "step,loss,infonce,scale,inplane,inplane_error_deg,num_pairs,lr_ae,lr_ist,samples_per_s,seconds\n";

TEST(TrainingPlot, DrawsFourPanelsFromTheRunCsvs) {
  const std::string dir = testing::CreateTestDir();
  std::string log = kLogHeader;
  for (int step = 5; step <= 200; step += 5) {
    const double l = 10.0 / (1 + step / 50.0);
    log += std::to_string(step) + "," + std::to_string(l) + "," + std::to_string(0.7 * l) + "," +
           std::to_string(0.2 * l) + "," + std::to_string(0.1 * l) + ",45,1000,1e-4,1e-4,2.5," + std::to_string(step) +
           "\n";
  }
  log += "205,1.0,0.5";  // a line cut by an interrupted run is ignored
  WriteTextFile(JoinPaths(dir, "log.csv"), log);
  WriteTextFile(JoinPaths(dir, "val.csv"),
                "step,num_queries,acc_20deg,acc_40deg,median_viewpoint_error_deg,median_inplane_error_deg,"
                "median_scale_error\n100,48,0.2,0.4,35,40,0.2\n200,48,0.3,0.6,25,30,0.15\n");
  WriteTrainingPlot(dir);
  const cv::Mat image = cv::imread(JoinPaths(dir, "plot.png"));
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 2 * 640);
  EXPECT_EQ(image.rows, 2 * 400);

  // The trainer's current log also has inplane_norm: drawn as one more line of the fourth panel.
  std::string with_norm = "step,loss,infonce,scale,inplane,inplane_error_deg,num_pairs,lr_ae,lr_ist,samples_per_s,"
                          "seconds,inplane_norm\n";
  for (int step = 5; step <= 200; step += 5) {
    with_norm += std::to_string(step) + ",3,2,0.5,0.5,45,1000,1e-4,1e-4,2.5," + std::to_string(step) + ",1.2\n";
  }
  WriteTextFile(JoinPaths(dir, "log.csv"), with_norm);
  WriteTrainingPlot(dir);
  const cv::Mat with_norm_image = cv::imread(JoinPaths(dir, "plot.png"));
  ASSERT_EQ(with_norm_image.size(), image.size());
  const cv::Rect fourth(640, 400, 640, 400);
  EXPECT_GT(cv::norm(with_norm_image(fourth), image(fourth), cv::NORM_L1), 0.0);
}

TEST(TrainingPlot, WorksWithoutValidationAndNamesAMissingOrBrokenLog) {
  const std::string dir = testing::CreateTestDir();
  try {
    WriteTrainingPlot(dir);
    FAIL() << "no log.csv: expected an error";
  } catch (const gigapose::Error& e) {
    EXPECT_NE(std::string(e.what()).find("log.csv"), std::string::npos) << e.what();
  }
  WriteTextFile(JoinPaths(dir, "log.csv"), std::string(kLogHeader) + "5,1,1,1,1,1,1,1,1,1,1\n");
  EXPECT_NO_THROW(WriteTrainingPlot(dir, JoinPaths(dir, "other.png")));
  EXPECT_TRUE(FileExists(JoinPaths(dir, "other.png")));
  WriteTextFile(JoinPaths(dir, "log.csv"), std::string(kLogHeader) + "5,1,x,1,1,1,1,1,1,1,1\n");
  EXPECT_THROW(WriteTrainingPlot(dir), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
