#include "gigapose/mesh/ply_io.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <opencv2/imgcodecs.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

template <typename T>
void Put(std::string* out, T value, bool big_endian = false) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if (big_endian) std::reverse(bytes, bytes + sizeof(T));
  out->append(bytes, sizeof(T));
}

std::string WriteFile(const std::string& dir, const std::string& name, const std::string& bytes) {
  const std::string path = JoinPaths(dir, name);
  WriteBinaryFile(path, bytes.data(), bytes.size());
  return path;
}

void ExpectErrorMentions(const std::function<void()>& f, const std::string& a, const std::string& b = "") {
  try {
    f();
    FAIL() << "no error thrown";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(a), std::string::npos) << what;
    if (!b.empty()) {
      EXPECT_NE(what.find(b), std::string::npos) << what;
    }
  }
}

TEST(PlyIo, AsciiWithColorsNormalsAndQuad) {
  const std::string dir = testing::CreateTestDir();
  const std::string path = WriteFile(dir, "a.ply",
                                     "ply\r\nformat ascii 1.0\ncomment hello\nelement vertex 4\n"
                                     "property float x\nproperty float y\nproperty float z\n"
                                     "property float nx\nproperty float ny\nproperty float nz\n"
                                     "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                                     "property uchar alpha\n"
                                     "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                     "0 0 0 0 0 1 255 0 0 255\n"
                                     "10 0 0 0 0 1 0 255 0 255\n"
                                     "10 +10 0 0 0 1 0 0 255 255\n"
                                     "0 10 -2.5e-1 0 0 1 51 102 153 128\n"
                                     "4 0 1 2 3\n");
  const TriangleMesh mesh = ReadPly(path);
  ASSERT_EQ(mesh.vertices.size(), 4u);
  ASSERT_EQ(mesh.faces.size(), 2u);  // quad -> fan of 2 triangles
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.faces[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh.vertices[2], Eigen::Vector3f(10, 10, 0));
  EXPECT_FLOAT_EQ(mesh.vertices[3].z(), -0.25f);
  ASSERT_TRUE(mesh.HasNormals());
  EXPECT_EQ(mesh.normals[1], Eigen::Vector3f(0, 0, 1));
  ASSERT_TRUE(mesh.HasColors());
  EXPECT_EQ(mesh.colors[0], Eigen::Vector3f(1, 0, 0));
  EXPECT_NEAR(mesh.colors[3].y(), 0.4f, 1e-6);
  EXPECT_FALSE(mesh.HasTexcoords());
  EXPECT_NO_THROW(mesh.Check());
}

TEST(PlyIo, BinaryLittleEndianFirstDataByte0x0A) {
  // x of the first vertex has bits 0x4120000A: its first (little-endian) byte is 0x0A, the byte
  // Assimp's reader skips.
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const uint32_t bits = 0x4120000A;
  float x0;
  std::memcpy(&x0, &bits, 4);
  const float xyz[9] = {x0, 0, 0, 20, 0, 0, 0, 30, 0};
  for (float v : xyz) Put(&bytes, v);
  Put<uint8_t>(&bytes, 3);
  for (int32_t i : {0, 1, 2}) Put(&bytes, i);
  const size_t header_end = bytes.find("end_header\n") + std::strlen("end_header\n");
  ASSERT_EQ(static_cast<unsigned char>(bytes[header_end]), 0x0A);
  const std::string dir = testing::CreateTestDir();
  const TriangleMesh mesh = ReadPly(WriteFile(dir, "le.ply", bytes));
  ASSERT_EQ(mesh.vertices.size(), 3u);
  uint32_t got;
  std::memcpy(&got, &mesh.vertices[0].x(), 4);
  EXPECT_EQ(got, bits);
  EXPECT_EQ(mesh.vertices[1], Eigen::Vector3f(20, 0, 0));
  EXPECT_EQ(mesh.vertices[2], Eigen::Vector3f(0, 30, 0));
  ASSERT_EQ(mesh.faces.size(), 1u);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
}

TEST(PlyIo, BinaryBigEndianDoublesUnknownPropertiesAndElements) {
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\nobj_info test\nelement vertex 3\nproperty double x\n"
      "property int flags\nproperty double y\nproperty double z\nproperty list uchar float extra\n"
      "property float texture_u\nproperty float texture_v\nproperty float red\nproperty float green\n"
      "property float blue\n"
      "element face 1\nproperty uchar kind\nproperty list int uint vertex_index\nproperty short tag\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";
  const double xyz[3][3] = {{1.5, -2.25, 3}, {100, 0, 0}, {0, 100, 0.125}};
  for (int i = 0; i < 3; ++i) {
    Put(&bytes, xyz[i][0], true);
    Put<int32_t>(&bytes, 77, true);
    Put(&bytes, xyz[i][1], true);
    Put(&bytes, xyz[i][2], true);
    Put<uint8_t>(&bytes, 2);
    Put(&bytes, 9.0f, true);
    Put(&bytes, 8.0f, true);
    Put(&bytes, 0.25f * i, true);
    Put(&bytes, 0.5f, true);
    Put(&bytes, 0.1f * i, true);
    Put(&bytes, 0.2f, true);
    Put(&bytes, 1.0f, true);
  }
  Put<uint8_t>(&bytes, 5);
  Put<int32_t>(&bytes, 3, true);
  for (uint32_t i : {2u, 1u, 0u}) Put(&bytes, i, true);
  Put<int16_t>(&bytes, -1, true);
  Put<int32_t>(&bytes, 0, true);
  Put<int32_t>(&bytes, 1, true);
  const std::string dir = testing::CreateTestDir();
  const TriangleMesh mesh = ReadPly(WriteFile(dir, "be.ply", bytes));
  ASSERT_EQ(mesh.vertices.size(), 3u);
  EXPECT_EQ(mesh.vertices[0], Eigen::Vector3f(1.5f, -2.25f, 3));
  EXPECT_EQ(mesh.vertices[2], Eigen::Vector3f(0, 100, 0.125f));
  ASSERT_TRUE(mesh.HasTexcoords());
  EXPECT_EQ(mesh.texcoords[2], Eigen::Vector2f(0.5f, 0.5f));
  ASSERT_TRUE(mesh.HasColors());
  EXPECT_NEAR(mesh.colors[1].x(), 0.1f, 1e-7);
  EXPECT_EQ(mesh.colors[1].z(), 1.0f);
  ASSERT_EQ(mesh.faces.size(), 1u);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(2, 1, 0));
}

TEST(PlyIo, TextureFileAndTexcoords) {
  const std::string dir = testing::CreateTestDir();
  // 2x2 PNG: top-left red, top-right green, bottom-left blue, bottom-right white (written as BGR).
  cv::Mat bgr(2, 2, CV_8UC3);
  bgr.at<cv::Vec3b>(0, 0) = {0, 0, 255};
  bgr.at<cv::Vec3b>(0, 1) = {0, 255, 0};
  bgr.at<cv::Vec3b>(1, 0) = {255, 0, 0};
  bgr.at<cv::Vec3b>(1, 1) = {255, 255, 255};
  ASSERT_TRUE(cv::imwrite(JoinPaths(dir, "tex.png"), bgr));
  const std::string path = WriteFile(dir, "t.ply",
                                     "ply\nformat ascii 1.0\ncomment TextureFile tex.png \nelement vertex 3\n"
                                     "property float x\nproperty float y\nproperty float z\n"
                                     "property float s\nproperty float t\n"
                                     "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                     "0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n");
  const TriangleMesh mesh = ReadPly(path);
  ASSERT_TRUE(mesh.HasTexcoords());
  EXPECT_EQ(mesh.texcoords[1], Eigen::Vector2f(1, 0));
  ASSERT_EQ(mesh.materials.size(), 1u);
  ASSERT_TRUE(mesh.HasTexture());
  const cv::Mat& rgb = mesh.materials[0].texture;
  EXPECT_EQ(rgb.type(), CV_8UC3);
  EXPECT_EQ(rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));  // red, in RGB order
  EXPECT_EQ(rgb.at<cv::Vec3b>(1, 0), cv::Vec3b(0, 0, 255));  // blue
  EXPECT_EQ(mesh.materials[0].texture_path, JoinPaths(dir, "tex.png"));

  PlyReadOptions no_texture;
  no_texture.load_texture = false;
  const TriangleMesh untextured = ReadPly(path, no_texture);
  EXPECT_TRUE(untextured.materials.at(0).texture.empty());
  EXPECT_EQ(untextured.materials[0].texture_path, JoinPaths(dir, "tex.png"));
}

TEST(PlyIo, PerCornerTexcoordsSplitVertices) {
  const std::string dir = testing::CreateTestDir();
  const std::string path = WriteFile(dir, "corner.ply",
                                     "ply\nformat ascii 1.0\nelement vertex 4\n"
                                     "property float x\nproperty float y\nproperty float z\n"
                                     "element face 2\nproperty list uchar float texcoord\n"
                                     "property list uchar int vertex_indices\nend_header\n"
                                     "0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
                                     "6 0 0 1 0 1 1 3 0 1 2\n6 0.5 0.5 0.25 0.75 0 1 3 0 2 3\n");
  const TriangleMesh mesh = ReadPly(path);
  ASSERT_EQ(mesh.faces.size(), 2u);
  ASSERT_EQ(mesh.vertices.size(), 6u);
  ASSERT_EQ(mesh.texcoords.size(), 6u);
  EXPECT_EQ(mesh.vertices[mesh.faces[1][0]], Eigen::Vector3f(0, 0, 0));
  EXPECT_EQ(mesh.texcoords[mesh.faces[1][0]], Eigen::Vector2f(0.5f, 0.5f));  // same vertex, other UV
  EXPECT_EQ(mesh.texcoords[mesh.faces[0][0]], Eigen::Vector2f(0, 0));
  EXPECT_EQ(mesh.vertices[mesh.faces[1][2]], Eigen::Vector3f(0, 1, 0));
  EXPECT_EQ(mesh.texcoords[mesh.faces[1][2]], Eigen::Vector2f(0, 1));
  EXPECT_NO_THROW(mesh.Check());
}

TEST(PlyIo, TruncatedBinaryNamesTheFile) {
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 9; ++i) Put(&bytes, 1.0f * i);
  Put<uint8_t>(&bytes, 3);
  Put<int32_t>(&bytes, 0);  // two indices missing
  const std::string dir = testing::CreateTestDir();
  const std::string path = WriteFile(dir, "truncated.ply", bytes);
  ExpectErrorMentions([&] { ReadPly(path); }, path, "truncated");
  // Cut inside the vertex block, too (declared counts larger than the data).
  const std::string short_path = WriteFile(dir, "short.ply", bytes.substr(0, bytes.size() - 30));
  ExpectErrorMentions([&] { ReadPly(short_path); }, short_path, "truncated");
}

TEST(PlyIo, CorruptInputsGiveErrorsNamingTheFile) {
  const std::string dir = testing::CreateTestDir();
  const std::string not_ply = WriteFile(dir, "x.ply", "solid cube\n");
  ExpectErrorMentions([&] { ReadPly(not_ply); }, not_ply, "not a PLY");
  const std::string no_end = WriteFile(dir, "noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\n");
  ExpectErrorMentions([&] { ReadPly(no_end); }, no_end, "end_header");
  const std::string bad_value = WriteFile(dir, "bad.ply",
                                          "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                          "property float y\nproperty float z\nend_header\n1 abc 3\n");
  ExpectErrorMentions([&] { ReadPly(bad_value); }, bad_value, "abc");
  const std::string bad_index = WriteFile(dir, "index.ply",
                                          "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                          "property float y\nproperty float z\nelement face 1\n"
                                          "property list uchar int vertex_indices\nend_header\n1 2 3\n3 0 0 7\n");
  ExpectErrorMentions([&] { ReadPly(bad_index); }, bad_index, "index 7");
  const std::string huge = WriteFile(dir, "huge.ply",
                                     "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
                                     "property float x\nproperty float y\nproperty float z\nend_header\n");
  ExpectErrorMentions([&] { ReadPly(huge); }, huge, "truncated");
  ExpectErrorMentions([&] { ReadPly(JoinPaths(dir, "missing.ply")); }, JoinPaths(dir, "missing.ply"));
}

TEST(PlyIo, RoundTripAsciiAndBinaryWithTexture) {
  cv::Mat texture(4, 4, CV_8UC3, cv::Scalar(10, 20, 30));  // RGB
  TriangleMesh mesh = MakeQuadMesh(50, texture);
  mesh.colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.2f, 0.4f, 0.6f}};
  mesh.vertices[0] = {-25.123456f, -25, 1e-3f};
  const std::string dir = testing::CreateTestDir();
  for (bool binary : {false, true}) {
    const std::string path = JoinPaths(dir, binary ? "bin.ply" : "ascii.ply");
    WritePly(path, mesh, binary);
    const std::string head = ReadTextFile(path).substr(0, 40);
    EXPECT_NE(head.find(binary ? "binary_little_endian" : "ascii"), std::string::npos);
    const TriangleMesh back = ReadPly(path);
    ASSERT_EQ(back.vertices.size(), mesh.vertices.size());
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      EXPECT_EQ(back.vertices[i], mesh.vertices[i]);  // shortest round-trip float text is exact
      EXPECT_EQ(back.normals[i], mesh.normals[i]);
      EXPECT_EQ(back.texcoords[i], mesh.texcoords[i]);
      EXPECT_LT((back.colors[i] - mesh.colors[i]).cwiseAbs().maxCoeff(), 0.5f / 255 + 1e-6f);
    }
    EXPECT_EQ(back.faces, mesh.faces);
    ASSERT_TRUE(back.HasTexture());
    EXPECT_EQ(back.materials[0].texture.at<cv::Vec3b>(1, 1), cv::Vec3b(10, 20, 30));
  }
}

TEST(PlyIo, ZeroFacesIsReturnedAsSuch) {
  const std::string dir = testing::CreateTestDir();
  const std::string path = WriteFile(dir, "points.ply",
                                     "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                                     "property float y\nproperty float z\nelement face 0\n"
                                     "property list uchar int vertex_indices\nend_header\n0 0 0\n1 1 1\n");
  const TriangleMesh mesh = ReadPly(path);
  EXPECT_EQ(mesh.vertices.size(), 2u);
  EXPECT_TRUE(mesh.faces.empty());
}

// Fuzzing regressions (docs/FUZZING.md; the inputs are also in fuzz/corpus/ply/).
TEST(PlyIo, FuzzFaceElementBeforeTheVerticesIsCheckedAgainstTheVertexCount) {
  // Faces declared before the vertices were checked against INT_MAX only: the mesh came back with index 7 of 3
  // vertices (an out-of-bounds read in every user; the per-corner texcoord split read it at once).
  const std::string bad =
      "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex 3\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n3 0 1 7\n0 0 0\n1 0 0\n0 1 0\n";
  ExpectErrorMentions([&] { ParsePly(bad.data(), bad.size(), "face_first.ply"); }, "face_first.ply",
                      "vertex index 7 outside [0, 3)");
  // The same order with valid indices still reads.
  std::string good = bad;
  good.replace(good.find("3 0 1 7"), 7, "3 0 1 2");
  const TriangleMesh mesh = ParsePly(good.data(), good.size(), "face_first.ply");
  ASSERT_EQ(mesh.faces.size(), 1u);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.vertices.size(), 3u);
}

TEST(PlyIo, FuzzElementWithoutPropertiesAndAHugeCountIsSkippedAtOnce) {
  // An element with no properties has no data; its count (here 10^14) was looped over instance by instance (a
  // hang).
  const std::string bytes =
      "ply\nformat ascii 1.0\nelement junk 99999999999999\nelement vertex 1\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n1 2 3\n";
  const TriangleMesh mesh = ParsePly(bytes.data(), bytes.size(), "junk.ply");
  ASSERT_EQ(mesh.vertices.size(), 1u);
  EXPECT_EQ(mesh.vertices[0], Eigen::Vector3f(1, 2, 3));
}

}  // namespace
}  // namespace gigapose
