#pragma once

// BOP results CSV (bop_toolkit inout.load_bop_results / save_bop_results, docs/REFERENCE.md §11.3):
//
//   scene_id,im_id,obj_id,score,R,t,time
//   2,96,6,0.9998,r11 r12 r13 r21 r22 r23 r31 r32 r33,tx ty tz,37.42
//
// R row-major (9 space-separated numbers), t in mm, time = seconds per image (the same on every row of
// an image; -1 if unknown). The header line is optional. The multi-hypothesis variant has an extra
// 8th column `instance_id` (scene_id,im_id,obj_id,instance_id,score,R,t,time is NOT used; the column
// is appended last).

#include <string>
#include <vector>

#include <Eigen/Core>

namespace gigapose {

struct BopEstimate {
  int scene_id = 0, im_id = 0, obj_id = 0;
  double score = 1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam_from_obj rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // cam_from_obj translation, mm
  double time = -1;                                 // seconds per image, -1 = unknown
  int instance_id = -1;                             // multi-hypothesis variant only
  int line = 0;                                     // 1-based line in the file it was read from (0 = not read)
};

struct BopResultsReadOptions {
  // Max |R R^T - I| entry accepted (BOP GT rotations themselves deviate by ~1e-4).
  double orthonormal_tolerance = 1e-2;
  // check_consistent_timings: all rows of one image must have the same time (bop_toolkit tolerance 0.001 s).
  double time_tolerance = 0.001;
  bool check_times = true;
  void Check() const;
};

struct BopResults {
  std::vector<BopEstimate> estimates;  // file order
  bool has_header = false;
  bool has_instance_id = false;
};

// Throws gigapose::Error naming the file, the line and the value on: a wrong field count, a
// non-numeric value, a rotation that is not orthonormal (det <= 0 or |R R^T - I| > tolerance), a
// non-finite value, or inconsistent times within an image.
BopResults ReadBopResults(const std::string& path, const BopResultsReadOptions& options = BopResultsReadOptions());
BopResults ParseBopResults(const std::string& text, const std::string& name,
                           const BopResultsReadOptions& options = BopResultsReadOptions());

// Formats numbers with the shortest representation that round-trips (as Python's repr). If
// `with_instance_id`, writes the 8-column variant.
std::string FormatBopResults(const std::vector<BopEstimate>& estimates, bool header = true,
                             bool with_instance_id = false);
void WriteBopResults(const std::string& path, const std::vector<BopEstimate>& estimates, bool header = true,
                     bool with_instance_id = false);

}  // namespace gigapose
