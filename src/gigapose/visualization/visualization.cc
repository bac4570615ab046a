#include "gigapose/visualization/visualization.h"

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/render/renderer.h"
#include "gigapose/render/template_renderer.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

const cv::Scalar kGreen(40, 220, 40), kRed(230, 40, 40), kYellow(250, 220, 0), kCyan(0, 220, 250),
    kWhite(255, 255, 255);

void Label(cv::Mat& image, const std::string& text, int y = 18) {
  cv::putText(image, text, cv::Point(6, y), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(image, text, cv::Point(6, y), cv::FONT_HERSHEY_SIMPLEX, 0.5, kWhite, 1, cv::LINE_AA);
}

void DrawContour(cv::Mat& image, const cv::Mat& mask, const cv::Scalar& color, int thickness = 2) {
  if (mask.empty()) return;
  std::vector<std::vector<cv::Point>> contours;
  cv::Mat binary = mask != 0;
  cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(image, contours, -1, color, thickness, cv::LINE_AA);
}

cv::Mat FitHeight(const cv::Mat& image, int height) {
  cv::Mat out;
  const double s = static_cast<double>(height) / image.rows;
  cv::resize(image, out, cv::Size(static_cast<int>(image.cols * s + 0.5), height), 0, 0, cv::INTER_AREA);
  return out;
}

cv::Mat TemplateCropRgb(const TemplateBank& bank, int n) {
  const cv::Mat crop = bank.CropRgb(n);
  if (!crop.empty()) return crop;
  cv::Mat mask(224, 224, CV_8U, const_cast<uint8_t*>(bank.Mask(n)));
  cv::Mat rgb;
  cv::cvtColor(mask * 255, rgb, cv::COLOR_GRAY2RGB);
  return rgb;
}

}  // namespace

cv::Mat DrawEstimate(const VisualizationInputs& inputs, const EstimateReport& report, const TemplateBank& bank,
                     int hypothesis) {
  GP_CHECK(!inputs.rgb.empty() && inputs.rgb.type() == CV_8UC3) << "visualisation needs the RGB query image";
  const int height = 448;
  // Panel 1: input + detection.
  cv::Mat input = inputs.rgb.clone();
  if (!inputs.detection_mask.empty()) {
    cv::Mat overlay = input.clone();
    overlay.setTo(kCyan, inputs.detection_mask != 0);
    cv::addWeighted(input, 0.6, overlay, 0.4, 0, input);
  }
  const BoxXyxy& box = report.query_box;
  cv::rectangle(input, cv::Rect(box.x1, box.y1, box.width(), box.height()), kYellow, 2);
  Label(input, "input + detection");
  cv::Mat panel1 = FitHeight(input, height);

  const bool has = hypothesis >= 0 && hypothesis < static_cast<int>(report.hypotheses.size());
  // Panel 2: correspondences between query crop and nearest template crop (each 224, stacked to 448 high).
  cv::Mat query_crop = report.query_crop_rgb.empty() ? cv::Mat(224, 224, CV_8UC3, cv::Scalar::all(0))
                                                     : report.query_crop_rgb.clone();
  cv::Mat template_crop = has ? TemplateCropRgb(bank, report.hypotheses[hypothesis].template_id)
                              : cv::Mat(224, 224, CV_8UC3, cv::Scalar::all(0));
  cv::Mat pair;
  cv::hconcat(query_crop, template_crop, pair);
  if (has) {
    const PoseHypothesis& h = report.hypotheses[hypothesis];
    for (size_t i = 0; i < h.matches.size(); ++i) {
      const PatchMatch& m = h.matches[i];
      // The query patch centre in its (possibly in-plane rotated) crop, drawn in the detection's crop.
      const Eigen::Vector2d centre = m.query.Centre();
      const Eigen::Vector3d qc = h.detection_crop_from_query_crop * Eigen::Vector3d(centre.x(), centre.y(), 1);
      const cv::Point q(static_cast<int>(std::lround(qc.x())), static_cast<int>(std::lround(qc.y())));
      const cv::Point t(kCropSize + static_cast<int>(m.templ.Centre().x()), static_cast<int>(m.templ.Centre().y()));
      const cv::Scalar color = h.inliers[i] ? kGreen : kRed;
      cv::line(pair, q, t, color, 1, cv::LINE_AA);
      cv::circle(pair, q, 2, color, -1);
      cv::circle(pair, t, 2, color, -1);
    }
  }
  cv::Mat panel2 = FitHeight(pair, height / 2);
  {
    const std::string text = has ? "query | template " + std::to_string(report.hypotheses[hypothesis].template_id) +
                                       "  inliers " + std::to_string(report.hypotheses[hypothesis].num_inliers) + "/" +
                                       std::to_string(report.hypotheses[hypothesis].matches.size())
                                 : "no hypothesis";
    Label(panel2, text);
  }
  // Panel 3 (below panel 2): template contour aligned by M over the query crop.
  cv::Mat aligned = query_crop.clone();
  if (has) {
    const PoseHypothesis& h = report.hypotheses[hypothesis];
    cv::Mat template_mask(224, 224, CV_8U, const_cast<uint8_t*>(bank.Mask(h.template_id)));
    cv::Mat warped;
    cv::Mat m(2, 3, CV_64F);
    for (int r = 0; r < 2; ++r) {
      for (int c = 0; c < 3; ++c) m.at<double>(r, c) = h.query_crop_from_template_crop(r, c);
    }
    cv::warpAffine(template_mask * 255, warped, m, cv::Size(224, 224), cv::INTER_NEAREST);
    DrawContour(aligned, warped, kGreen, 2);
  }
  cv::Mat aligned_panel = FitHeight(aligned, height / 2);
  Label(aligned_panel, "template aligned by M");
  cv::Mat pad(height / 2, panel2.cols - aligned_panel.cols, CV_8UC3, cv::Scalar::all(30));
  cv::Mat lower;
  cv::hconcat(aligned_panel, pad, lower);
  cv::Mat column;
  cv::vconcat(panel2, lower, column);
  // Panel 4: pose contour over the input.
  cv::Mat pose = inputs.rgb.clone();
  DrawContour(pose, inputs.gt_mask, kYellow, 2);
  DrawContour(pose, inputs.pose_mask, kGreen, 2);
  std::string text = report.success ? "estimated pose (green)" : "FAILED: " + report.failure_reason;
  if (!inputs.gt_mask.empty()) text += ", ground truth (yellow)";
  Label(pose, text);
  if (has) {
    char score[64];
    std::snprintf(score, sizeof(score), "score %.3f", report.hypotheses[hypothesis].score);
    Label(pose, score, 38);
  }
  cv::Mat panel4 = FitHeight(pose, height);
  cv::Mat out;
  cv::hconcat(std::vector<cv::Mat>{panel1, column, panel4}, out);
  return out;
}

cv::Mat DrawEstimateWithMesh(const cv::Mat& rgb, const cv::Mat& detection_mask, const EstimateReport& report,
                             const TemplateBank& bank, const TriangleMesh* mesh, const CameraIntrinsics& camera,
                             const Rigid3d* gt) {
  VisualizationInputs vis;
  vis.rgb = rgb;
  vis.detection_mask = detection_mask;
  if (mesh) {
    RendererOptions render_options;
    render_options.width = rgb.cols;
    render_options.height = rgb.rows;
    auto renderer = Renderer::Create(render_options);
    renderer->AddMesh(0, *mesh);
    if (!report.hypotheses.empty()) {
      vis.pose_mask = renderer->Render({{0, report.hypotheses[0].cam_from_obj}}, camera).ForegroundMask();
    }
    if (gt) vis.gt_mask = renderer->Render({{0, *gt}}, camera).ForegroundMask();
  }
  return DrawEstimate(vis, report, bank);
}

void WriteTemplateContactSheet(const std::string& path, const TemplateBank& bank) {
  std::vector<cv::Mat> crops;  // the bank's template crops (BGR PNG) as RGBA
  for (size_t i = 0; i < bank.crop_png.size(); ++i) {
    const cv::Mat bgr = cv::imdecode(bank.crop_png[i], cv::IMREAD_COLOR);
    cv::Mat rgba;
    cv::cvtColor(bgr, rgba, cv::COLOR_BGR2RGBA);
    const cv::Mat mask(kCropSize, kCropSize, CV_8U, const_cast<uint8_t*>(bank.Mask(i)));
    cv::Mat alpha = mask > 0;
    cv::insertChannel(alpha, rgba, 3);
    crops.push_back(rgba);
  }
  if (!crops.empty()) WriteContactSheet(path, crops);
}

}  // namespace gigapose
