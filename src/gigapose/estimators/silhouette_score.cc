#include "gigapose/estimators/silhouette_score.h"

#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"

namespace gigapose {

double AlignedSilhouetteIoU(const uint8_t* template_mask, const Eigen::Matrix3d& query_crop_from_template_crop,
                            const cv::Mat& query_mask, int crop_size) {
  GP_CHECK(template_mask != nullptr) << "AlignedSilhouetteIoU: no template mask";
  GP_CHECK(query_mask.type() == CV_8UC1 && query_mask.rows == crop_size && query_mask.cols == crop_size)
      << "AlignedSilhouetteIoU: the query mask must be " << crop_size << " x " << crop_size << " CV_8U, got "
      << query_mask.cols << " x " << query_mask.rows << " of type " << query_mask.type();
  const cv::Mat source(crop_size, crop_size, CV_8UC1, const_cast<uint8_t*>(template_mask));
  const Eigen::Matrix3d& M = query_crop_from_template_crop;
  const cv::Mat affine = (cv::Mat_<double>(2, 3) << M(0, 0), M(0, 1), M(0, 2), M(1, 0), M(1, 1), M(1, 2));
  cv::Mat warped;
  cv::warpAffine(source, warped, affine, cv::Size(crop_size, crop_size), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  const cv::Mat a = warped > 0, b = query_mask > 0;
  const int intersection = cv::countNonZero(a & b), union_count = cv::countNonZero(a | b);
  return union_count == 0 ? 0.0 : static_cast<double>(intersection) / union_count;
}

}  // namespace gigapose
