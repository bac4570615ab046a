#include "gigapose/mesh/triangle_mesh.h"

#include <cmath>

#include "gigapose/util/check.h"

namespace gigapose {

bool TriangleMesh::HasTexture() const {
  if (texcoords.empty()) return false;
  for (const MeshMaterial& material : materials) {
    if (!material.texture.empty()) return true;
  }
  return false;
}

void TriangleMesh::Check() const {
  const std::string name = source_path.empty() ? std::string("<mesh>") : "'" + source_path + "'";
  GP_CHECK(!vertices.empty()) << "mesh " << name << " has no vertices";
  GP_CHECK(!faces.empty()) << "mesh " << name << " has no faces (a point cloud cannot be rendered)";
  const int n = static_cast<int>(vertices.size());
  for (size_t i = 0; i < faces.size(); ++i) {
    const Eigen::Vector3i& f = faces[i];
    GP_CHECK(f.minCoeff() >= 0 && f.maxCoeff() < n)
        << "mesh " << name << " face " << i << " has a vertex index out of range [0, " << n << ")";
  }
  for (size_t i = 0; i < vertices.size(); ++i) {
    GP_CHECK(vertices[i].allFinite()) << "mesh " << name << " vertex " << i << " is not finite";
  }
  GP_CHECK(normals.empty() || normals.size() == vertices.size()) << "mesh " << name << " normal count mismatch";
  GP_CHECK(colors.empty() || colors.size() == vertices.size()) << "mesh " << name << " colour count mismatch";
  GP_CHECK(texcoords.empty() || texcoords.size() == vertices.size()) << "mesh " << name << " texcoord count mismatch";
  GP_CHECK(face_materials.empty() || face_materials.size() == faces.size())
      << "mesh " << name << " face material count mismatch";
  for (int m : face_materials) {
    GP_CHECK(m >= 0 && (m < static_cast<int>(materials.size()) || (materials.empty() && m == 0)))
        << "mesh " << name << " face material index " << m << " out of range";
  }
}

Eigen::Vector3f TriangleMesh::MinCorner() const {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY);
  for (const auto& v : vertices) lo = lo.cwiseMin(v);
  return lo;
}

Eigen::Vector3f TriangleMesh::MaxCorner() const {
  Eigen::Vector3f hi = Eigen::Vector3f::Constant(-INFINITY);
  for (const auto& v : vertices) hi = hi.cwiseMax(v);
  return hi;
}

void TriangleMesh::ComputeVertexNormals() {
  normals.assign(vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& f : faces) {
    const Eigen::Vector3f n = (vertices[f[1]] - vertices[f[0]]).cross(vertices[f[2]] - vertices[f[0]]);
    for (int k = 0; k < 3; ++k) normals[f[k]] += n;
  }
  for (auto& n : normals) {
    const float norm = n.norm();
    n = norm > 0 ? Eigen::Vector3f(n / norm) : Eigen::Vector3f(0, 0, 1);
  }
}

void TriangleMesh::Transform(float scale, const Eigen::Vector3f& offset) {
  for (auto& v : vertices) v = scale * v + offset;
}

Eigen::Matrix3Xd VerticesAsMatrix(const TriangleMesh& mesh) {
  Eigen::Matrix3Xd points(3, mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) points.col(i) = mesh.vertices[i].cast<double>();
  return points;
}

TriangleMesh MakeBoxMesh(const Eigen::Vector3f& size, const Eigen::Vector3f& color) {
  TriangleMesh mesh;
  const Eigen::Vector3f h = size / 2;
  // 6 faces x 4 vertices (so that normals are per face).
  const int axes[6][3] = {{0, 1, 2}, {0, 1, 2}, {1, 2, 0}, {1, 2, 0}, {2, 0, 1}, {2, 0, 1}};
  for (int face = 0; face < 6; ++face) {
    const int u = axes[face][0], v = axes[face][1], w = axes[face][2];
    const float sign = face % 2 == 0 ? 1.0f : -1.0f;
    const int base = static_cast<int>(mesh.vertices.size());
    const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    for (const auto& c : corners) {
      Eigen::Vector3f p;
      p[u] = c[0] * h[u];
      p[v] = c[1] * h[v];
      p[w] = sign * h[w];
      mesh.vertices.push_back(p);
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[w] = sign;
      mesh.normals.push_back(n);
      mesh.colors.push_back(color);
    }
    // (u, v, w) is a right-handed cyclic permutation, so CCW in (u, v) faces +w.
    if (sign > 0) {
      mesh.faces.emplace_back(base, base + 1, base + 2);
      mesh.faces.emplace_back(base, base + 2, base + 3);
    } else {
      mesh.faces.emplace_back(base, base + 2, base + 1);
      mesh.faces.emplace_back(base, base + 3, base + 2);
    }
  }
  return mesh;
}

TriangleMesh MakeQuadMesh(float size, const cv::Mat& texture_rgb) {
  TriangleMesh mesh;
  const float h = size / 2;
  mesh.vertices = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  mesh.normals.assign(4, Eigen::Vector3f(0, 0, 1));
  mesh.texcoords = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}};
  MeshMaterial material;
  material.name = "quad";
  material.texture = texture_rgb;
  mesh.materials.push_back(material);
  return mesh;
}

}  // namespace gigapose
