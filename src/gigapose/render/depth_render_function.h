#pragma once

// A depth-rendering function over meshes looked up by id: depth (H x W CV_32F, camera z in mm, 0 = background) of
// mesh `obj_id` at cam_from_obj (R, t in mm) with intrinsics K at width x height. It has the signature of the BOP
// evaluator's DepthRenderer (eval/bop19_evaluator.h, for VSD). The renderer is created on the first call and each
// mesh is uploaded once; call it from one thread.

#include <functional>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

using MeshLookup = std::function<const TriangleMesh&(int obj_id)>;
using DepthRenderFunction = std::function<cv::Mat(int obj_id, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                                  const Eigen::Matrix3d& K, int width, int height)>;

DepthRenderFunction MakeDepthRenderFunction(MeshLookup meshes);

}  // namespace gigapose
