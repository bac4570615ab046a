#include "gigapose/mesh/mesh_io.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "gigapose/mesh/assimp_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

std::string WriteFile(const std::string& dir, const std::string& name, const std::string& bytes) {
  const std::string path = JoinPaths(dir, name);
  WriteBinaryFile(path, bytes.data(), bytes.size());
  return path;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// A 2x2 PNG: RGB red, green / blue, white (rows top to bottom).
void WriteTexture(const std::string& path) {
  cv::Mat bgr(2, 2, CV_8UC3);
  bgr.at<cv::Vec3b>(0, 0) = {0, 0, 255};
  bgr.at<cv::Vec3b>(0, 1) = {0, 255, 0};
  bgr.at<cv::Vec3b>(1, 0) = {255, 0, 0};
  bgr.at<cv::Vec3b>(1, 1) = {255, 255, 255};
  ASSERT_TRUE(cv::imwrite(path, bgr));
}

// A unit square in z = 0 as OBJ (metres if scale 0.1 m).
std::string SquareObj(const std::string& mtl, float side) {
  const std::string s = std::to_string(side);
  return "mtllib " + mtl + "\nv 0 0 0\nv " + s + " 0 0\nv " + s + " " + s + " 0\nv 0 " + s +
         " 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nusemtl tex\nf 1/1/1 2/2/1 3/3/1 4/4/1\n";
}

TEST(MeshIo, ObjMtlWithTexture) {
  const std::string dir = testing::CreateTestDir();
  WriteTexture(JoinPaths(dir, "tex.png"));
  WriteFile(dir, "a.mtl", "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd tex.png  \n");
  const std::string path = WriteFile(dir, "a.obj", SquareObj("a.mtl", 40));
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, MeshLoadOptions(), &report);
  EXPECT_EQ(report.loader, "assimp");
  EXPECT_EQ(mesh.faces.size(), 2u);
  EXPECT_EQ(mesh.vertices.size(), 4u);
  ASSERT_TRUE(mesh.HasTexture());
  ASSERT_TRUE(mesh.HasTexcoords());
  EXPECT_TRUE(mesh.HasNormals());
  // Texcoord of the vertex at (40, 40) is (1, 1).
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    if ((mesh.vertices[i] - Eigen::Vector3f(40, 40, 0)).norm() < 1e-5) {
      EXPECT_EQ(mesh.texcoords[i], Eigen::Vector2f(1, 1));
    }
  }
  int textured = -1;
  for (size_t m = 0; m < mesh.materials.size(); ++m)
    if (!mesh.materials[m].texture.empty()) textured = static_cast<int>(m);
  ASSERT_GE(textured, 0);
  EXPECT_EQ(mesh.materials[textured].texture.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));  // RGB
  EXPECT_NEAR(report.diameter_mm, std::sqrt(2.0) * 40, 1e-4);
  EXPECT_TRUE(report.warnings.empty());
}

TEST(MeshIo, SweetHome3dStyleObj) {
  // Two materials (one Kd-coloured, one textured through an absolute Windows path whose basename
  // lies beside the OBJ), and an `l` line element that must be dropped, not fail the import.
  const std::string dir = testing::CreateTestDir();
  WriteTexture(JoinPaths(dir, "wood.png"));
  WriteFile(dir, "chair.mtl",
            "newmtl red_paint\nKd 0.8 0.1 0.1\n\n"
            "newmtl wood\nKd 0.3 0.2 0.1\nmap_Kd C:\\Documents and Settings\\user\\textures\\wood.png\n");
  const std::string path = WriteFile(dir, "chair.obj",
                                     "mtllib chair.mtl\n"
                                     "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\n"
                                     "v 0 0 5\nv 10 0 5\nv 10 10 5\n"
                                     "vt 0 0\nvt 1 0\nvt 1 1\n"
                                     "g seat\nusemtl red_paint\nf 1 2 3\nf 1 3 4\n"
                                     "l 1 5\n"
                                     "g back\nusemtl wood\nf 5/1 6/2 7/3\n");
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, MeshLoadOptions(), &report);
  ASSERT_EQ(mesh.faces.size(), 3u);
  ASSERT_EQ(mesh.face_materials.size(), 3u);
  int red = -1, wood = -1;
  for (size_t m = 0; m < mesh.materials.size(); ++m) {
    if (mesh.materials[m].name == "red_paint") red = static_cast<int>(m);
    if (mesh.materials[m].name == "wood") wood = static_cast<int>(m);
  }
  ASSERT_GE(red, 0);
  ASSERT_GE(wood, 0);
  EXPECT_LT((mesh.materials[red].diffuse_color - Eigen::Vector3f(0.8f, 0.1f, 0.1f)).norm(), 1e-6);
  EXPECT_TRUE(mesh.materials[red].texture.empty());
  ASSERT_FALSE(mesh.materials[wood].texture.empty());
  EXPECT_EQ(mesh.materials[wood].texture_path, JoinPaths(dir, "wood.png"));
  int red_faces = 0, wood_faces = 0;
  for (int m : mesh.face_materials) {
    red_faces += m == red;
    wood_faces += m == wood;
  }
  EXPECT_EQ(red_faces, 2);
  EXPECT_EQ(wood_faces, 1);
  EXPECT_TRUE(mesh.HasTexcoords());
  EXPECT_NO_THROW(mesh.Check());
}

TEST(MeshIo, MissingTextureFallsBackToKd) {
  const std::string dir = testing::CreateTestDir();
  WriteFile(dir, "m.mtl", "newmtl tex\nKd 0.1 0.2 0.3\nmap_Kd /nonexistent/dir/none.jpg\n");
  const TriangleMesh mesh = LoadMesh(WriteFile(dir, "m.obj", SquareObj("m.mtl", 20)));
  ASSERT_FALSE(mesh.materials.empty());
  EXPECT_FALSE(mesh.HasTexture());
  bool found = false;
  for (const auto& m : mesh.materials) found |= (m.diffuse_color - Eigen::Vector3f(0.1f, 0.2f, 0.3f)).norm() < 1e-6;
  EXPECT_TRUE(found);
}

std::string StlTriangle(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
  std::string s = "  facet normal 0 0 1\n    outer loop\n";
  for (const auto& v : {a, b, c})
    s += "      vertex " + std::to_string(v.x()) + " " + std::to_string(v.y()) + " " + std::to_string(v.z()) + "\n";
  return s + "    endloop\n  endfacet\n";
}

TEST(MeshIo, StlAsciiAndBinary) {
  const std::string dir = testing::CreateTestDir();
  const Eigen::Vector3f p[4] = {{0, 0, 0}, {30, 0, 0}, {0, 40, 0}, {0, 0, 120}};
  const int tris[4][3] = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  std::string ascii = "solid tet\n";
  for (const auto& t : tris) ascii += StlTriangle(p[t[0]], p[t[1]], p[t[2]]);
  ascii += "endsolid tet\n";
  std::string binary(80, ' ');
  const uint32_t n = 4;
  binary.append(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : tris) {
    const float normal[3] = {0, 0, 0};
    binary.append(reinterpret_cast<const char*>(normal), 12);
    for (int k = 0; k < 3; ++k) binary.append(reinterpret_cast<const char*>(p[t[k]].data()), 12);
    binary.append(2, '\0');
  }
  for (const auto& [name, bytes] : std::vector<std::pair<std::string, std::string>>{{"ascii.stl", ascii},
                                                                                     {"binary.STL", binary}}) {
    const TriangleMesh mesh = LoadMesh(WriteFile(dir, name, bytes));
    EXPECT_EQ(mesh.faces.size(), 4u) << name;
    EXPECT_EQ(mesh.vertices.size(), 4u) << name;  // JoinIdenticalVertices
    EXPECT_TRUE(mesh.HasNormals()) << name;
    EXPECT_NEAR(MeshDiameter(mesh.vertices), std::sqrt(40.0 * 40 + 120 * 120), 1e-4) << name;
  }
}

TEST(MeshIo, PlyDispatchIsCaseInsensitiveAndComputesNormals) {
  const std::string dir = testing::CreateTestDir();
  const std::string path = WriteFile(dir, "tri.PLY",
                                     "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                     "property float y\nproperty float z\nelement face 1\n"
                                     "property list uchar int vertex_indices\nend_header\n0 0 0\n10 0 0\n0 10 0\n"
                                     "3 0 1 2\n");
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, MeshLoadOptions(), &report);
  EXPECT_EQ(report.loader, "ply");
  EXPECT_TRUE(report.normals_computed);
  ASSERT_TRUE(mesh.HasNormals());
  EXPECT_LT((mesh.normals[0] - Eigen::Vector3f(0, 0, 1)).norm(), 1e-6);
}

TEST(MeshIo, ErrorsNameTheFile) {
  const std::string dir = testing::CreateTestDir();
  const std::string points = WriteFile(dir, "points.ply",
                                       "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                                       "property float y\nproperty float z\nelement face 0\n"
                                       "property list uchar int vertex_indices\nend_header\n0 0 0\n1 1 1\n");
  std::string error = ErrorOf([&] { LoadMesh(points); });
  EXPECT_NE(error.find(points), std::string::npos) << error;
  EXPECT_NE(error.find("no faces"), std::string::npos) << error;

  const std::string missing = JoinPaths(dir, "nope/missing.obj");
  error = ErrorOf([&] { LoadMesh(missing); });
  EXPECT_NE(error.find(missing), std::string::npos) << error;

  std::string truncated_bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  truncated_bytes.append(20, '\1');
  const std::string truncated = WriteFile(dir, "cut.ply", truncated_bytes);
  error = ErrorOf([&] { LoadMesh(truncated); });
  EXPECT_NE(error.find(truncated), std::string::npos) << error;

  const std::string garbage_stl = WriteFile(dir, "garbage.stl", std::string(50, '\x07'));
  error = ErrorOf([&] { LoadMesh(garbage_stl); });
  EXPECT_NE(error.find(garbage_stl), std::string::npos) << error;

  const std::string unknown = WriteFile(dir, "thing.xyz123", "hello\n");
  error = ErrorOf([&] { LoadMesh(unknown); });
  EXPECT_NE(error.find(unknown), std::string::npos) << error;

  EXPECT_THROW(ParseMeshUnits("km"), Error);
}

TEST(MeshIo, AssimpAbortInChildBecomesError) {
  // A binary PLY whose first data byte is 0x0A makes the Debian Assimp read every value one byte
  // off (docs/REFERENCE.md §13): garbage polygons, and its debug build aborts in Triangulate. Our
  // LoadMesh never gives PLY to Assimp; here we do so on purpose to check the child-process guard.
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n";
  const uint32_t bits = 0x4120000A;
  float x0;
  std::memcpy(&x0, &bits, 4);
  const float xyz[15] = {x0, 0, 0, 20, 0, 0, 20, 20, 0, 0, 20, 0, 5, 5, 5};
  bytes.append(reinterpret_cast<const char*>(xyz), sizeof(xyz));
  const uint8_t four = 4, three = 3;
  const int32_t quad[4] = {0, 1, 2, 3}, tri[3] = {0, 1, 4};
  bytes.append(reinterpret_cast<const char*>(&four), 1);
  bytes.append(reinterpret_cast<const char*>(quad), sizeof(quad));
  bytes.append(reinterpret_cast<const char*>(&three), 1);
  bytes.append(reinterpret_cast<const char*>(tri), sizeof(tri));
  const std::string dir = testing::CreateTestDir();
  const std::string path = WriteFile(dir, "assimp_bug.ply", bytes);
  // Our reader gets it right.
  const TriangleMesh ours = LoadMesh(path);
  EXPECT_EQ(ours.faces.size(), 3u);
  uint32_t got;
  std::memcpy(&got, &ours.vertices[0].x(), 4);
  EXPECT_EQ(got, bits);
  // Assimp in a child: the debug build's assert aborts the child (SIGABRT); the caller survives and
  // gets an Error naming the file and the signal.
  std::string error;
  try {
    LoadMeshWithAssimp(path);
  } catch (const Error& e) {
    error = e.what();
  }
  EXPECT_NE(error.find(path), std::string::npos) << error;
  EXPECT_NE(error.find("signal 6"), std::string::npos) << error;
}

TEST(MeshIo, AssimpInProcessGivesTheSameMesh) {
  const std::string dir = testing::CreateTestDir();
  WriteTexture(JoinPaths(dir, "tex.png"));
  WriteFile(dir, "a.mtl", "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd tex.png\n");
  const std::string path = WriteFile(dir, "a.obj", SquareObj("a.mtl", 40));
  AssimpLoadOptions in_process;
  in_process.use_subprocess = false;
  const TriangleMesh a = LoadMeshWithAssimp(path, in_process);
  const TriangleMesh b = LoadMeshWithAssimp(path);
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.texcoords, b.texcoords);
  ASSERT_EQ(a.materials.size(), 1u);
  EXPECT_EQ(a.materials[0].texture_path, b.materials[0].texture_path);
}

TEST(MeshIo, UnitsMetresAndAutoWarning) {
  const std::string dir = testing::CreateTestDir();
  WriteFile(dir, "m.mtl", "newmtl tex\nKd 0.5 0.5 0.5\n");
  const std::string path = WriteFile(dir, "metres.obj", SquareObj("m.mtl", 0.1f));  // 10 cm square, in metres
  MeshLoadOptions metres;
  metres.units = MeshUnits::kMetres;
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, metres, &report);
  EXPECT_NEAR(mesh.MaxCorner().x(), 100.0f, 1e-4);
  EXPECT_NEAR(report.diameter_mm, std::sqrt(2.0) * 100, 1e-3);
  EXPECT_TRUE(report.warnings.empty());
  EXPECT_EQ(report.scale, 1000.0);

  MeshLoadOptions cm;
  cm.units = MeshUnits::kCentimetres;
  EXPECT_NEAR(LoadMesh(path, cm).MaxCorner().x(), 1.0f, 1e-5);

  MeshLoadReport auto_report;
  const TriangleMesh raw = LoadMesh(path, MeshLoadOptions(), &auto_report);
  EXPECT_NEAR(raw.MaxCorner().x(), 0.1f, 1e-6);
  ASSERT_EQ(auto_report.warnings.size(), 1u);
  EXPECT_EQ(auto_report.warnings[0], UnitRuleWarning(path, auto_report.diameter_mm));
  EXPECT_NE(auto_report.warnings[0].find("units m"), std::string::npos);
  EXPECT_NE(auto_report.warnings[0].find("YCB"), std::string::npos);
  EXPECT_NE(auto_report.warnings[0].find(path), std::string::npos);
  EXPECT_TRUE(UnitRuleWarning(path, 150).empty());
  EXPECT_FALSE(UnitRuleWarning(path, 20000).empty());
  EXPECT_EQ(ParseMeshUnits("m"), MeshUnits::kMetres);
  EXPECT_EQ(ParseMeshUnits("auto"), MeshUnits::kAuto);
}

TEST(MeshIo, SaveMeshPlyRoundTrip) {
  const std::string dir = testing::CreateTestDir();
  const TriangleMesh box = MakeBoxMesh(Eigen::Vector3f(80, 50, 30), Eigen::Vector3f(0.2f, 0.4f, 0.6f));
  for (bool binary : {false, true}) {
    const std::string path = JoinPaths(dir, binary ? "box_bin.ply" : "box.ply");
    SaveMeshPly(path, box, binary);
    const TriangleMesh back = LoadMesh(path);
    EXPECT_EQ(back.vertices, box.vertices);
    EXPECT_EQ(back.faces, box.faces);
    EXPECT_EQ(back.normals, box.normals);
    ASSERT_TRUE(back.HasColors());
  }
}

// --- Real files.

// The element count a PLY header declares ("element <name> N"; the header is ASCII in both formats).
int64_t PlyHeaderCount(const std::string& path, const std::string& element) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line) && line.rfind("end_header", 0) != 0) {
    std::istringstream words(line);
    std::string keyword, name;
    int64_t count = -1;
    if (words >> keyword >> name >> count && keyword == "element" && name == element) return count;
  }
  ADD_FAILURE() << path << " declares no element " << element;
  return -1;
}

// The repository's LM-O example (examples/lmo_obj5: the official BOP models/ mesh of object 5, and its
// models_info entry in example.json).
TEST(MeshIoReal, LmoAsciiPlyLoadsFast) {
  const std::string dir = JoinPaths(testing::SourceDir(), "examples/lmo_obj5");
  const std::string path = JoinPaths(dir, "obj_000005.ply");
  // CPU time, not wall time: the test machine's cores are shared.
  const std::clock_t start = std::clock();
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, MeshLoadOptions(), &report);
  const double seconds = double(std::clock() - start) / CLOCKS_PER_SEC;
  EXPECT_EQ(static_cast<int64_t>(mesh.vertices.size()), PlyHeaderCount(path, "vertex"));
  EXPECT_EQ(static_cast<int64_t>(mesh.faces.size()), PlyHeaderCount(path, "face"));
  EXPECT_TRUE(mesh.HasColors());
  EXPECT_TRUE(mesh.HasNormals());
  EXPECT_FALSE(report.normals_computed);
  EXPECT_LT(seconds, 0.5) << "LoadMesh of the 2.5 MB ASCII PLY took " << seconds << " s";
  std::printf("LoadMesh(%s): %.3f s CPU\n", path.c_str(), seconds);
  const nlohmann::json example = ReadJsonFile(JoinPaths(dir, "example.json"));
  EXPECT_NEAR(report.diameter_mm, example.at("model_info").at("diameter").get<double>(), 1e-3);
  EXPECT_TRUE(report.warnings.empty());
}

TEST(MeshIoReal, LmoBinaryPlyLoads) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini/models_eval");
  const std::string dir = testing::SharedPath("data/lmo-mini/models_eval");
  const std::string path = JoinPaths(dir, "obj_000005.ply");
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, MeshLoadOptions(), &report);
  EXPECT_EQ(static_cast<int64_t>(mesh.vertices.size()), PlyHeaderCount(path, "vertex"));
  EXPECT_EQ(static_cast<int64_t>(mesh.faces.size()), PlyHeaderCount(path, "face"));
  const ModelInfo info = ReadModelsInfo(JoinPaths(dir, "models_info.json")).at(5);
  EXPECT_NEAR(report.diameter_mm, info.diameter, 0.2);
}

TEST(MeshIoReal, YcbObjInMetresWithTexture) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/models/ycbv");
  const std::string dir = testing::SharedPath("data/models/ycbv");
  const std::string path = JoinPaths(dir, "002_master_chef_can/textured.obj");
  MeshLoadOptions options;
  options.units = MeshUnits::kMetres;
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, options, &report);
  ASSERT_TRUE(mesh.HasTexture());
  const MeshMaterial* textured = nullptr;
  for (const auto& m : mesh.materials)
    if (!m.texture.empty()) textured = &m;
  ASSERT_NE(textured, nullptr);
  EXPECT_EQ(std::filesystem::path(textured->texture_path).filename(), "texture_map.jpg");  // trailing space trimmed
  EXPECT_EQ(textured->texture.type(), CV_8UC3);
  // models_info.json of the folder: obj_id 1 is 002_master_chef_can, diameter computed from these vertices.
  const ModelInfo info = ReadModelsInfo(JoinPaths(dir, "models_info.json")).at(1);
  EXPECT_NEAR(report.diameter_mm, info.diameter, 0.01 * info.diameter);
  EXPECT_TRUE(report.warnings.empty());
  // The same file with kAuto breaks the unit rule.
  MeshLoadOptions auto_options;
  auto_options.load_textures = false;
  MeshLoadReport auto_report;
  LoadMesh(path, auto_options, &auto_report);
  ASSERT_EQ(auto_report.warnings.size(), 1u);
  EXPECT_NE(auto_report.warnings[0].find("units m"), std::string::npos);
}

TEST(MeshIoReal, TlessStlMatchesModelsInfo) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/models/tless");
  const std::string dir = testing::SharedPath("data/models/tless");
  const TriangleMesh mesh = LoadMesh(JoinPaths(dir, "obj_000002.stl"));
  const ModelInfo expected = ReadModelsInfo(JoinPaths(dir, "models_info.json")).at(2);
  const ModelInfo computed = ComputeModelInfo(mesh);
  EXPECT_NEAR(computed.diameter, expected.diameter, 1e-3);
  EXPECT_LT((computed.size - expected.size).cwiseAbs().maxCoeff(), 1e-3);
}

}  // namespace
}  // namespace gigapose
