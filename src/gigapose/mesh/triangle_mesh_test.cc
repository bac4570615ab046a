#include <gtest/gtest.h>

#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

TEST(TriangleMesh, BoxIsClosedAndOutward) {
  const TriangleMesh box = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  EXPECT_NO_THROW(box.Check());
  EXPECT_EQ(box.faces.size(), 12u);
  EXPECT_LT((box.MaxCorner() - Eigen::Vector3f(40, 25, 15)).norm(), 1e-6);
  // Every face normal points away from the centre.
  for (const auto& f : box.faces) {
    const Eigen::Vector3f n = (box.vertices[f[1]] - box.vertices[f[0]]).cross(box.vertices[f[2]] - box.vertices[f[0]]);
    const Eigen::Vector3f c = (box.vertices[f[0]] + box.vertices[f[1]] + box.vertices[f[2]]) / 3;
    EXPECT_GT(n.dot(c), 0);
  }
}

TEST(TriangleMesh, CheckNamesTheProblem) {
  TriangleMesh mesh;
  mesh.source_path = "points.ply";
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}};
  try {
    mesh.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("points.ply"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("no faces"), std::string::npos);
  }
  mesh.faces = {{0, 1, 5}};
  EXPECT_THROW(mesh.Check(), Error);
}

}  // namespace
}  // namespace gigapose
