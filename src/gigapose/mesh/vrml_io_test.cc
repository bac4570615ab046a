#include "gigapose/mesh/vrml_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// The shape of a KiCad StepUp file (kicad-packages3d): materials defined in geometry-less shapes first, then
// shapes that reuse them; one quad, one triangle, a comment, commas between and inside triples.
constexpr const char* kKicadStyle = R"(#VRML V2.0 utf8
#kicad StepUp wrl exported
# a comment { with braces }
Shape {
	appearance Appearance {material DEF PIN-01 Material {
		ambientIntensity 0.271
		diffuseColor 0.824 0.82 0.781
		shininess 0.7
		}
	}
}
Shape {
	appearance Appearance {material DEF BODY Material {
		diffuseColor 0.148 0.145 0.145
		}
	}
}
Shape { geometry IndexedFaceSet
{ creaseAngle 0.50 coordIndex [0,1,2,3,-1]
coord Coordinate { point [0 0 0,1 0 0,1 1 0,0 1 0]
}}
appearance Appearance{material USE BODY }
}
Shape { geometry IndexedFaceSet
{ coordIndex [0,1,2,-1]
coord Coordinate { point [0 0 1, 1 0 1, 0 1 1]
}}
appearance Appearance{material USE PIN-01 }
}
)";

std::string ErrorOf(const std::string& text) {
  try {
    ParseVrml(text, "bad.wrl");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Vrml, KicadStyleShapesBecomeTrianglesWithTheirMaterials) {
  const TriangleMesh mesh = ParseVrml(kKicadStyle, "part.wrl");
  ASSERT_EQ(mesh.vertices.size(), 7u);
  ASSERT_EQ(mesh.faces.size(), 3u);  // the quad as two triangles, then the triangle
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.faces[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh.faces[2], Eigen::Vector3i(4, 5, 6));  // indices offset by the first shape's 4 points
  EXPECT_EQ(mesh.vertices[5], Eigen::Vector3f(1, 0, 1));
  ASSERT_EQ(mesh.face_materials.size(), 3u);
  const MeshMaterial& body = mesh.materials[mesh.face_materials[0]];
  const MeshMaterial& pin = mesh.materials[mesh.face_materials[2]];
  EXPECT_EQ(body.name, "BODY");
  EXPECT_EQ(pin.name, "PIN-01");
  EXPECT_EQ(mesh.face_materials[1], mesh.face_materials[0]);
  EXPECT_TRUE(body.diffuse_color.isApprox(Eigen::Vector3f(0.148f, 0.145f, 0.145f)));
  EXPECT_TRUE(pin.diffuse_color.isApprox(Eigen::Vector3f(0.824f, 0.82f, 0.781f)));
  mesh.Check();
}

TEST(Vrml, CcwFalseFlipsTheWinding) {
  const std::string text =
      "#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { ccw FALSE coordIndex [0 1 2 -1] "
      "coord Coordinate { point [0 0 0 1 0 0 0 1 0] } } }\n";
  const TriangleMesh mesh = ParseVrml(text, "flip.wrl");
  ASSERT_EQ(mesh.faces.size(), 1u);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 2, 1));
  ASSERT_EQ(mesh.materials.size(), 1u);  // no material: the default grey one
  EXPECT_EQ(mesh.materials[0].name, "default");
}

TEST(Vrml, ShapesInGroupListsAreRead) {
  const std::string text =
      "#VRML V2.0 utf8\nGroup { children [ Shape { geometry IndexedFaceSet { coordIndex [0 1 2 -1] "
      "coord Coordinate { point [0 0 0 1 0 0 0 1 0] } } } Group { children [ ] } ] }\n";
  EXPECT_EQ(ParseVrml(text, "group.wrl").faces.size(), 1u);
  // A Transform anywhere (here inside a children list) would move its shapes: refused, not ignored.
  const std::string transformed = "#VRML V2.0 utf8\nGroup { children [ Transform { translation 1 0 0 } ] }\n";
  EXPECT_THROW(ParseVrml(transformed, "t.wrl"), Error);
}

TEST(Vrml, LoadMeshReadsWrlInKicadUnits) {
  const std::string dir = testing::CreateTestDir();
  const std::string path = JoinPaths(dir, "Part.WRL");
  WriteTextFile(path, kKicadStyle);
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(path, MeshLoadOptions(), &report);
  EXPECT_EQ(report.loader, "vrml");
  EXPECT_DOUBLE_EQ(report.scale, kKicadVrmlUnitMm);
  EXPECT_TRUE(mesh.vertices[2].isApprox(Eigen::Vector3f(2.54f, 2.54f, 0)));
  EXPECT_TRUE(mesh.HasNormals());
  MeshLoadOptions mm;
  mm.units = MeshUnits::kMillimetres;
  EXPECT_TRUE(LoadMesh(path, mm).vertices[2].isApprox(Eigen::Vector3f(1, 1, 0)));
}

TEST(Vrml, ErrorsNameTheFileAndTheProblem) {
  using ::testing::HasSubstr;
  const std::string header = "#VRML V2.0 utf8\n";
  EXPECT_THAT(ErrorOf("#VRML V1.0 ascii\n"), HasSubstr("not a VRML 2.0 file"));
  EXPECT_THAT(ErrorOf(header + "Transform { children [ ] }"), HasSubstr("Transform"));
  EXPECT_THAT(ErrorOf(header + "Shape { geometry IndexedFaceSet { coordIndex [0 1 7 -1] "
                               "coord Coordinate { point [0 0 0 1 0 0 0 1 0] } } }"),
              HasSubstr("coordIndex 7 but 3 points"));
  EXPECT_THAT(ErrorOf(header + "Shape { appearance Appearance { material USE NOPE } }"), HasSubstr("USE NOPE"));
  EXPECT_THAT(ErrorOf(header + "Shape { geometry IndexedFaceSet {"), HasSubstr("unclosed"));
  EXPECT_THAT(ErrorOf(header + "Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 x] } } }"),
              HasSubstr("expected a finite number"));
  EXPECT_THAT(ErrorOf(header + "Shape { geometry IndexedFaceSet { coord Coordinate { point [0 0 nan] } } }"),
              HasSubstr("expected a finite number"));
  EXPECT_THAT(ErrorOf(header + "Shape { geometry IndexedFaceSet { coordIndex [0 1 -2 -1] } }"),
              HasSubstr("coordIndex -2 is not"));
  EXPECT_THAT(ErrorOf(header + "Shape { geometry IndexedFaceSet { coordIndex [0 1 1e300 -1] } }"),
              HasSubstr("is not -1 or a point index"));
  EXPECT_THAT(ErrorOf(header + "}"), HasSubstr("bad.wrl"));
  // A file of shapes without faces parses to an empty mesh; LoadMesh then names the missing faces.
  const std::string dir = testing::CreateTestDir();
  const std::string path = JoinPaths(dir, "empty.wrl");
  WriteTextFile(path, "#VRML V2.0 utf8\nShape { appearance Appearance { material Material { } } }\n");
  try {
    LoadMesh(path);
    FAIL() << "a faceless VRML file loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("empty.wrl"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gigapose
