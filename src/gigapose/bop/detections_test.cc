#include "gigapose/bop/detections.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

TEST(CocoRle, ColumnMajorRunsStartingWithZeros) {
  // 3 rows x 2 cols; column-major order: (0,0)=1 (1,0)=1 (2,0)=0 (0,1)=0 (1,1)=1 (2,1)=1.
  cv::Mat mask = (cv::Mat_<uint8_t>(3, 2) << 255, 0, 255, 255, 0, 255);
  const CocoRle rle = EncodeRle(mask);
  EXPECT_EQ(rle.height, 3);
  EXPECT_EQ(rle.width, 2);
  EXPECT_EQ(rle.counts, (std::vector<uint32_t>{0, 2, 2, 2}));
  EXPECT_EQ(RleArea(rle), 4);
  const cv::Mat back = DecodeRle(rle);
  EXPECT_EQ(cv::countNonZero(back != (mask / 255)), 0);
}

TEST(CocoRle, CompressedStringAsPycocotools) {
  // Hand-derived with the rleToString algorithm: deltas from counts[i-2] for i > 2, 5 bits per char
  // + continuation bit 0x20, sign bit 0x10, offset 48.
  EXPECT_EQ(RleCountsToString({0, 5}), "05");
  EXPECT_EQ(RleCountsToString({3, 4, 2, 1}), "342M");  // 1 - 4 = -3 -> 29 -> 'M'
  EXPECT_EQ(RleCountsToString({100}), "T3");           // 100 = 4 + 3*32
  EXPECT_EQ(RleCountsFromString("342M"), (std::vector<uint32_t>{3, 4, 2, 1}));
  EXPECT_EQ(RleCountsFromString("T3"), (std::vector<uint32_t>{100}));
  EXPECT_THROW(RleCountsFromString("T"), Error);  // truncated
}

void ExpectRleRoundTrip(const cv::Mat& mask) {
  const CocoRle rle = EncodeRle(mask);
  EXPECT_EQ(RleArea(rle), cv::countNonZero(mask));
  EXPECT_EQ(RleCountsFromString(RleCountsToString(rle.counts)), rle.counts);
  EXPECT_EQ(cv::countNonZero(DecodeRle(rle) != (mask > 0) / 255), 0);
}

// The repository's LM-O example mask (examples/lmo_obj5: the visible mask of object 5 in LM-O scene 2, image 3).
TEST(CocoRle, RoundTripsTheExampleMask) {
  const cv::Mat mask =
      cv::imread(JoinPaths(testing::SourceDir(), "examples/lmo_obj5/mask_visib_000003_000001.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(mask.empty());
  ASSERT_GT(cv::countNonZero(mask), 0);
  ExpectRleRoundTrip(mask);
}

// Every GT instance's visible mask of the lmo-mini image.
TEST(CocoRle, RoundTripsRealMasks) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini");
  const BopDataset dataset(testing::SharedPath("data/lmo-mini"));
  const auto targets = dataset.ReadTargets();
  ASSERT_FALSE(targets.empty());
  const int scene = targets[0].scene_id, image = targets[0].im_id;
  const int num_gt = static_cast<int>(dataset.ImageGt(scene, image).size());
  ASSERT_GT(num_gt, 0);
  for (int gt_id = 0; gt_id < num_gt; ++gt_id) {
    SCOPED_TRACE("gt " + std::to_string(gt_id));
    ExpectRleRoundTrip(dataset.ReadMask(scene, image, gt_id, true));
  }
}

TEST(Detections, ReadsBothRleFormsAndWarnsOnEmptyMasks) {
  const std::string dir = testing::CreateTestDir();
  cv::Mat mask = cv::Mat::zeros(4, 5, CV_8U);
  mask(cv::Rect(1, 1, 2, 2)).setTo(1);
  std::vector<BopDetection> ds(2);
  ds[0].scene_id = 2;
  ds[0].image_id = 3;
  ds[0].category_id = 5;
  ds[0].bbox = {1, 1, 2, 2};
  ds[0].score = 0.9;
  ds[0].time = 0.1;
  ds[0].has_segmentation = true;
  ds[0].segmentation = EncodeRle(mask);
  ds[1] = ds[0];
  ds[1].segmentation = EncodeRle(cv::Mat::zeros(4, 5, CV_8U));
  for (bool compressed : {true, false}) {
    const std::string path = JoinPaths(dir, compressed ? "c.json" : "u.json");
    WriteDetections(path, ds, compressed);
    const DetectionsReadReport r = ReadDetections(path);
    ASSERT_EQ(r.detections.size(), 2u);
    EXPECT_EQ(r.detections[0].category_id, 5);
    EXPECT_EQ(r.detections[0].bbox, ds[0].bbox);
    EXPECT_EQ(r.detections[0].segmentation.counts, ds[0].segmentation.counts);
    EXPECT_EQ(cv::countNonZero(DecodeRle(r.detections[0].segmentation) != mask), 0);
    EXPECT_EQ(r.empty_masks, 1);
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_THAT(r.warnings[0], ::testing::AllOf(::testing::HasSubstr(path), ::testing::HasSubstr("entry 1"),
                                                ::testing::HasSubstr("empty segmentation mask")));
  }
  // Malformed entries name the file and the entry.
  const std::string bad = JoinPaths(dir, "bad.json");
  WriteTextFile(bad, R"([{"scene_id": 1, "image_id": 2, "category_id": 3, "bbox": [1, 2, 3],
                          "score": 1.0, "segmentation": {"size": [2, 2], "counts": [4]}}])");
  try {
    ReadDetections(bad);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::AllOf(::testing::HasSubstr("bad.json"), ::testing::HasSubstr("entry 0"),
                                           ::testing::HasSubstr("bbox")));
  }
  WriteTextFile(bad, R"([{"scene_id": 1, "image_id": 2, "category_id": 3, "segmentation": {"size": [2, 2], "counts": [3]}}])");
  EXPECT_THROW(ReadDetections(bad), Error);  // runs do not sum to h*w
}

// Fuzzing regressions (docs/FUZZING.md; the inputs are also in fuzz/corpus/detections/).
std::string ReadError(const std::string& dir, const std::string& name, const std::string& json) {
  const std::string path = JoinPaths(dir, name);
  WriteTextFile(path, json);
  try {
    ReadDetections(path);
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr(path));
    return e.what();
  }
  ADD_FAILURE() << name << " was read without an error";
  return "";
}

TEST(CocoRle, FuzzCompressedRunLongerThan32BitsIsAnError) {
  // 15 continuation characters shifted a 5-bit group by 60 and more places (undefined behaviour).
  try {
    RleCountsFromString("ooooooooooooooo0", "ctx");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::AllOf(::testing::HasSubstr("ctx"), ::testing::HasSubstr("longer than 7")));
  }
  // The longest run of a 32-bit count still decodes (7 characters).
  const std::vector<uint32_t> counts = {0, 0xffffffffu, 0, 0xfffffff0u};
  EXPECT_EQ(RleCountsFromString(RleCountsToString(counts)), counts);
}

TEST(Detections, FuzzOutOfRangeNumbersNameTheFieldAndTheFile) {
  const std::string dir = testing::CreateTestDir();
  const std::string head = R"([{"scene_id": 1, "image_id": 1, "category_id": 1, )";
  // A compressed run of 15 characters (undefined shift).
  EXPECT_THAT(ReadError(dir, "shift.json",
                        head + R"("segmentation": {"size": [1, 1], "counts": "ooooooooooooooo0"}}])"),
              ::testing::HasSubstr("longer than 7 characters"));
  // Ids beyond int: 1e300 was converted with undefined behaviour, 4294967297 silently became 1.
  EXPECT_THAT(ReadError(dir, "float_id.json", R"([{"scene_id": 1e300, "image_id": 1, "category_id": 1}])"),
              ::testing::AllOf(::testing::HasSubstr("scene_id"), ::testing::HasSubstr("1e+300")));
  EXPECT_THAT(ReadError(dir, "big_id.json", R"([{"scene_id": 1, "image_id": 4294967297, "category_id": 1}])"),
              ::testing::HasSubstr("image_id"));
  EXPECT_THAT(ReadError(dir, "half_id.json", R"([{"scene_id": 1, "im_id": 1, "obj_id": 2.5}])"),
              ::testing::HasSubstr("obj_id"));
  // A negative size with runs that sum to h*w = 0 was accepted (DecodeRle threw later, without the file).
  EXPECT_THAT(ReadError(dir, "negative.json", head + R"("segmentation": {"size": [-1, 0], "counts": []}}])"),
              ::testing::HasSubstr("segmentation height"));
  // A 60000 x 60000 mask in one run was accepted: 3.6 GB once decoded.
  EXPECT_THAT(ReadError(dir, "huge.json",
                        head + R"("segmentation": {"size": [60000, 60000], "counts": [3600000000]}}])"),
              ::testing::HasSubstr("segmentation height"));
  // A count beyond 32 bits was truncated.
  EXPECT_THAT(ReadError(dir, "count.json", head + R"("segmentation": {"size": [1, 1], "counts": [4294967297]}}])"),
              ::testing::HasSubstr("RLE count"));
  // Integral floats are still ids (as some writers print them).
  const std::string ok = JoinPaths(dir, "float_ok.json");
  WriteTextFile(ok, R"([{"scene_id": 2.0, "image_id": 3, "category_id": 5,
                         "segmentation": {"size": [2, 2.0], "counts": [1, 3]}}])");
  const DetectionsReadReport r = ReadDetections(ok);
  ASSERT_EQ(r.detections.size(), 1u);
  EXPECT_EQ(r.detections[0].scene_id, 2);
  EXPECT_EQ(r.detections[0].segmentation.width, 2);
  EXPECT_EQ(RleArea(r.detections[0].segmentation), 3);
}

}  // namespace
}  // namespace gigapose
