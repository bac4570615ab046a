// Fuzz target: the CNOS / BOP detections reader (bop/detections.h ReadDetections, with the COCO RLE string
// decoder). A returned segmentation must decode: non-negative size, runs summing to h*w (DecodeRle is run on
// masks up to 4 Mpx).

#include <cstddef>
#include <cstdint>

#include "fuzz_common.h"
#include "gigapose/bop/detections.h"

using namespace gigapose;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool quiet = (fuzz::QuietLogs(), true);
  (void)quiet;
  const std::string path = fuzz::WriteInput("fuzz-detections.json", data, size);
  fuzz::ExpectCleanError(path, [&] {
    const DetectionsReadReport report = ReadDetections(path);
    for (const BopDetection& d : report.detections) {
      if (!d.has_segmentation) continue;
      const CocoRle& rle = d.segmentation;
      if (rle.height < 0 || rle.width < 0) {
        fuzz::Fail("entry " + std::to_string(d.index) + ": negative mask size " + std::to_string(rle.height) + "x" +
                   std::to_string(rle.width) + " was accepted");
      }
      if (static_cast<int64_t>(rle.height) * rle.width <= (int64_t{1} << 22)) {
        try {
          const cv::Mat mask = DecodeRle(rle);
          if (cv::countNonZero(mask) != RleArea(rle)) fuzz::Fail("RleArea differs from the decoded mask");
        } catch (const Error& e) {
          fuzz::Fail("entry " + std::to_string(d.index) + " was accepted but does not decode: " + e.what());
        }
      }
    }
  });
  return 0;
}
