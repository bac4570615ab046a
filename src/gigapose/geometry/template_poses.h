#pragma once

// GigaPose template viewpoints (docs/REFERENCE.md §2.1, src/lib3d/create_template_poses.py).
//
// Camera positions are the vertices of an icosahedron (poles at +-z, upper ring z = +1/sqrt5 at
// azimuths 0, 72, ..., 288 deg, lower ring z = -1/sqrt5 at 36 + 72k deg), subdivided `level + 1`
// times (edge midpoints re-projected to the unit sphere): level 0 = 42, level 1 = 162 (the one
// GigaPose uses), level 2 = 642 views. Each camera looks at the object origin with the reference's
// look-at (helper up (0,0,-1), or (0,-1,0) at the poles) and is an OpenCV camera (z forward, y down).
//
// The object pose is cam_from_obj = [R_cam^T | (0, 0, distance)]: the object origin is always on the
// optical axis. The reference renders BOP objects at 400 mm (obj_poses_level1 translation x 0.4).
//
// Order: sorted by (elevation, azimuth) as the reference sorts; within a ring the reference's order
// depends on float noise, so only self-consistency (pose i <-> template i) matters.

#include <vector>

#include <Eigen/Core>

#include "gigapose/geometry/rigid3.h"

namespace gigapose {

// Unit-sphere vertices of the icosphere with `subdivisions` subdivisions (0 = the 12 icosahedron vertices).
std::vector<Eigen::Vector3d> IcosphereVertices(int subdivisions);

// The reference's look-at: rotation cam_from_world for a camera at `camera_position` looking at the origin.
Eigen::Matrix3d LookAtCamFromWorld(const Eigen::Vector3d& camera_position);

// Template object poses (cam_from_obj, mm) for template level 0, 1 or 2.
std::vector<Rigid3d> TemplatePoses(int level = 1, double distance_mm = 400.0);

// Number of views of a level: 42, 162 or 642.
int NumTemplateViews(int level);

// Index of the template whose viewing direction is nearest (the reference's NearestTemplateFinder:
// compares -R[2,:] of cam_from_obj rotations, i.e. the camera direction in object coordinates).
int NearestTemplateIndex(const std::vector<Rigid3d>& templates, const Eigen::Matrix3d& query_rotation);

// `count` of the views of `poses` (cam_from_obj), spread over the sphere: greedy farthest-point sampling of their
// viewing directions (as NearestTemplateIndex's), starting at view 0, ties to the lower index; in the order
// picked. All of them, in order, when count is 0 or at least poses.size().
std::vector<int> FarthestViews(const std::vector<Rigid3d>& poses, int count);

// Angle (degrees, [0, 180]) between the viewing directions of two cam_from_obj rotations (the same -R[2,:] as
// NearestTemplateIndex): the direction of the optical axis in object coordinates.
double ViewingAngleDeg(const Eigen::Matrix3d& rotation_a, const Eigen::Matrix3d& rotation_b);

// The pose as a camera looking along the ray through the object origin sees it: (R_ray^T R, (0, 0, |t|)), with
// R_ray = CamFromRay(t) (rotation.h). An object off the optical axis is seen from the direction of that ray, so
// this is the pose whose viewing direction (-R[2,:]) and in-plane angle a template can match; for an object
// on the axis (every template) it is the pose itself.
Rigid3d OnAxisPose(const Rigid3d& cam_from_obj);

// The viewpoint error of the evaluation: the angle (degrees) between the viewing directions of two poses along
// the rays to their object origins (ViewingAngleDeg of their OnAxisPose rotations). For a template and a
// centred query it equals ViewingAngleDeg.
double ViewingAngleAlongRayDeg(const Rigid3d& a, const Rigid3d& b);

// The in-plane angle (radians, [0, 2 pi)) of a pose about the ray to its object origin, relative to a template
// pose: InplaneAngleZxy(OnAxisPose(query).rotation, template rotation).
double InplaneAngleAlongRay(const Rigid3d& query, const Rigid3d& template_pose);

// `query` rotated about the ray to its object origin so that InplaneAngleAlongRay(result, template_pose) is
// `angle` (radians; exact when the two views coincide, within a degree or so for the nearest template).
// The viewing direction along the ray and the translation are unchanged.
Rigid3d WithInplaneAngleAlongRay(const Rigid3d& query, const Rigid3d& template_pose, double angle);

}  // namespace gigapose
