#pragma once

// The project's in-memory mesh. Units: millimetres, object (model) frame. Every loader converts to
// this (mesh_io.h); the renderer draws it; the evaluator samples its vertices.
//
// Appearance, in order of precedence when rendering a face:
//   1. the face's material has a texture and the mesh has texcoords -> texture colour;
//   2. the mesh has per-vertex colours -> interpolated vertex colour;
//   3. the face material's diffuse colour (default mid grey).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace gigapose {

struct MeshMaterial {
  std::string name;
  Eigen::Vector3f diffuse_color = Eigen::Vector3f(0.7f, 0.7f, 0.7f);  // RGB in [0, 1]
  cv::Mat texture;            // CV_8UC3, RGB order (not OpenCV's BGR); empty if none
  std::string texture_path;   // where the texture came from (for messages)
};

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;   // mm
  std::vector<Eigen::Vector3i> faces;      // vertex indices, counter-clockwise seen from outside
  std::vector<Eigen::Vector3f> normals;    // per vertex (optional: empty or vertices.size())
  std::vector<Eigen::Vector3f> colors;     // per vertex RGB in [0, 1] (optional)
  std::vector<Eigen::Vector2f> texcoords;  // per vertex UV, v up as in OBJ/PLY (optional)
  std::vector<int> face_materials;         // per face index into materials (optional: empty = material 0)
  std::vector<MeshMaterial> materials;     // may be empty (= one default material)
  std::string source_path;                 // file it was loaded from, for messages

  bool HasNormals() const { return !normals.empty(); }
  bool HasColors() const { return !colors.empty(); }
  bool HasTexcoords() const { return !texcoords.empty(); }
  bool HasTexture() const;

  // Throws gigapose::Error naming source_path on an inconsistent mesh: no faces, out-of-range
  // indices, attribute arrays of the wrong size, non-finite vertices.
  void Check() const;

  // Axis-aligned bounds (mm).
  Eigen::Vector3f MinCorner() const;
  Eigen::Vector3f MaxCorner() const;

  // Recomputes area-weighted per-vertex normals from the faces.
  void ComputeVertexNormals();

  // Applies x -> scale * x + offset to every vertex (normals unchanged for positive scale).
  void Transform(float scale, const Eigen::Vector3f& offset);
};

// The vertices as a 3 x N double matrix (mm): the point set of the BOP errors (eval/pose_error.h).
Eigen::Matrix3Xd VerticesAsMatrix(const TriangleMesh& mesh);

// Simple meshes for tests and synthetic scenes (mm, centred at the origin, outward faces).
TriangleMesh MakeBoxMesh(const Eigen::Vector3f& size, const Eigen::Vector3f& color = Eigen::Vector3f(0.7f, 0.7f, 0.7f));
// A square of side `size` in the z = 0 plane, facing +z, with texcoords (0,0) at (-s/2, -s/2) and (1,1) at (+s/2, +s/2).
TriangleMesh MakeQuadMesh(float size, const cv::Mat& texture_rgb);

}  // namespace gigapose
