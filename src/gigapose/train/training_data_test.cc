#include "gigapose/train/training_data.h"

#include <set>

#include <gtest/gtest.h>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

TEST(TrainingData, ParsesJavaProperties) {
  const auto props = ParseJavaProperties(
      "# comment\n! other\nname#1=Chair\\u00e9 one\ncategory#1 = Living room\nmodel#2=/a/b\\\n   c.obj\n"
      "key\\:x=v\\=w\n\n");
  ASSERT_EQ(props.size(), 4u);
  EXPECT_EQ(props[0].first, "name#1");
  EXPECT_EQ(props[0].second, "Chair\xc3\xa9 one");
  EXPECT_EQ(props[1].second, "Living room");
  EXPECT_EQ(props[2].second, "/a/bc.obj");
  EXPECT_EQ(props[3].first, "key:x");
  EXPECT_EQ(props[3].second, "v=w");
}

TEST(TrainingData, NormalizeCentresAndScales) {
  TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(30, 40, 120));
  mesh.Transform(1.0f, Eigen::Vector3f(100, -5, 7));
  NormalizeMesh(&mesh, 150.0);
  EXPECT_NEAR((mesh.MaxCorner() - mesh.MinCorner()).norm(), 150.0, 1e-3);
  EXPECT_LT((0.5f * (mesh.MaxCorner() + mesh.MinCorner())).norm(), 1e-3);
}

TEST(TrainingData, CorpusMeshRoundTripKeepsMaterials) {
  TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(50, 50, 50));
  mesh.materials.resize(2);
  mesh.materials[0].diffuse_color = Eigen::Vector3f(1, 0, 0);
  mesh.materials[1].diffuse_color = Eigen::Vector3f(0, 0.5f, 1);
  mesh.materials[1].texture = cv::Mat(8, 8, CV_8UC3, cv::Scalar(10, 20, 30));
  mesh.texcoords.assign(mesh.vertices.size(), Eigen::Vector2f(0.5f, 0.5f));
  mesh.face_materials.resize(mesh.faces.size());
  for (size_t i = 0; i < mesh.faces.size(); ++i) mesh.face_materials[i] = static_cast<int>(i % 2);
  const std::string dir = JoinPaths(testing::CreateTestDir(), "m");
  SaveCorpusMesh(dir, mesh);
  const TriangleMesh back = LoadCorpusMesh(dir);
  ASSERT_EQ(back.faces.size(), mesh.faces.size());
  EXPECT_EQ(back.face_materials, mesh.face_materials);
  ASSERT_EQ(back.materials.size(), 2u);
  EXPECT_NEAR(back.materials[1].diffuse_color.y(), 0.5f, 1e-6);
  ASSERT_FALSE(back.materials[1].texture.empty());
  EXPECT_EQ(back.materials[1].texture.at<cv::Vec3b>(3, 3), cv::Vec3b(10, 20, 30));
  EXPECT_TRUE(back.materials[0].texture.empty());
  EXPECT_TRUE(back.HasTexture());
  EXPECT_THROW(LoadCorpusMesh(JoinPaths(dir, "missing")), gigapose::Error);
}

// Needs the Debian package sweethome3d-furniture (scripts/setup.sh).
TEST(TrainingData, BuildsACachedCorpusFromSweetHome3d) {
  MeshCorpusOptions options;
  options.cache_dir = testing::CreateTestDir();
  options.max_meshes = 4;
  const MeshCorpusReport report = BuildMeshCorpus(options);
  EXPECT_FALSE(report.from_cache);
  ASSERT_GE(report.meshes.size(), 3u) << report.BriefReport();
  EXPECT_GT(report.num_excluded_category, 0);
  for (const CorpusEntry& e : report.meshes) {
    EXPECT_NE(e.category, "Doors and windows");
    EXPECT_NE(e.category, "Characters");
    const TriangleMesh mesh = LoadCorpusMesh(e.dir);
    EXPECT_EQ(static_cast<int>(mesh.faces.size()), e.num_faces);
    EXPECT_NEAR((mesh.MaxCorner() - mesh.MinCorner()).norm(), options.diameter_mm, 0.01 * options.diameter_mm);
  }
  const MeshCorpusReport again = BuildMeshCorpus(options);
  EXPECT_TRUE(again.from_cache);
  EXPECT_EQ(again.meshes.size(), report.meshes.size());
  MeshCorpusOptions bad = options;
  bad.furniture_dir = "/nonexistent/furniture";
  bad.force = true;
  EXPECT_THROW(BuildMeshCorpus(bad), gigapose::Error);
  bad = options;
  bad.diameter_mm = -1;
  EXPECT_THROW(BuildMeshCorpus(bad), gigapose::Error);
}

// Needs sweethome3d-furniture (one model of it); the KiCad folders are written here in the kicad-packages3d layout.
TEST(TrainingData, KicadModelsJoinTheCorpusPerFamily) {
  const std::string kicad = testing::CreateTestDir();
  const std::string triangle =
      "#VRML V2.0 utf8\nShape { appearance Appearance { material DEF BODY Material { diffuseColor 0.1 0.1 0.1 } }\n"
      "geometry IndexedFaceSet { coordIndex [0 1 2 -1 0 2 3 -1] coord Coordinate { point [0 0 0 4 0 0 4 2 1 0 2 1] } } "
      "}\n";
  for (const char* family : {"Package_DIP.3dshapes", "Resistor_THT.3dshapes"}) {
    CreateDirs(JoinPaths(kicad, family));
    for (const char* name : {"a.wrl", "b.wrl", "c.wrl"}) WriteTextFile(JoinPaths(JoinPaths(kicad, family), name), triangle);
    WriteTextFile(JoinPaths(JoinPaths(kicad, family), "a.step"), "not a mesh");
  }
  CreateDirs(JoinPaths(kicad, "not_a_family"));
  MeshCorpusOptions options;
  options.cache_dir = testing::CreateTestDir();
  options.max_meshes = 1;
  options.kicad_dir = kicad;
  options.kicad_per_family = 2;
  const MeshCorpusReport report = BuildMeshCorpus(options);
  ASSERT_EQ(report.meshes.size(), 5u) << report.BriefReport();  // 1 furniture + 2 families x 2
  std::set<std::string> ids;
  for (size_t i = 1; i < report.meshes.size(); ++i) {
    const CorpusEntry& e = report.meshes[i];
    ids.insert(e.id);
    EXPECT_EQ(e.category.rfind("KiCad ", 0), 0u) << e.category;
    const TriangleMesh mesh = LoadCorpusMesh(e.dir);
    EXPECT_EQ(mesh.faces.size(), 2u);
    EXPECT_NEAR((mesh.MaxCorner() - mesh.MinCorner()).norm(), options.diameter_mm, 1e-3 * options.diameter_mm);
    ASSERT_EQ(mesh.materials.size(), 1u);
    EXPECT_TRUE(mesh.materials[0].diffuse_color.isApprox(Eigen::Vector3f(0.1f, 0.1f, 0.1f)));
  }
  EXPECT_EQ(ids, (std::set<std::string>{"KiCad_Package_DIP_0", "KiCad_Package_DIP_1", "KiCad_Resistor_THT_0",
                                        "KiCad_Resistor_THT_1"}));
  // The KiCad options are part of the signature: a furniture-only corpus in the same folder is rebuilt.
  MeshCorpusOptions furniture_only = options;
  furniture_only.kicad_dir.clear();
  EXPECT_NE(furniture_only.Signature(), options.Signature());
  MeshCorpusOptions bad = options;
  bad.kicad_dir = "/nonexistent/kicad";
  bad.force = true;
  try {
    BuildMeshCorpus(bad);
    FAIL() << "a missing KiCad folder was accepted";
  } catch (const gigapose::Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/kicad"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gigapose
