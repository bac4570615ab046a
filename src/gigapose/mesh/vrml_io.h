#pragma once

// A reader of the VRML 2.0 (.wrl) subset that KiCad's 3D component models use (Debian kicad-packages3d, written
// by KiCad StepUp; ../shared/docs/training-data.md §4.3): Shape nodes (at the top level or in Group nodes), each an IndexedFaceSet with
// coordIndex + coord Coordinate { point [...] } and an Appearance whose Material is defined once (DEF name Material
// { diffuseColor r g b ... }) and reused (material USE name). Polygons are fan-triangulated (ccw FALSE flips
// them); every shape's material becomes a MeshMaterial with its diffuse colour, and the faces keep its index.
// Coordinates are returned as stored (KiCad writes them in units of 0.1 inch = 2.54 mm: LoadMesh scales them).
//
// Anything outside the subset that would change the geometry (Transform, Inline, PROTO, USE of a node other than
// a Material) throws gigapose::Error naming the file, as do syntax errors and out-of-range indices; fields that do
// not (normals, creaseAngle, the other material fields, IndexedLineSet / PointSet geometry) are ignored.

#include <string>

#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

// The unit of KiCad's VRML files, in mm.
constexpr double kKicadVrmlUnitMm = 2.54;

// Reads `path`; throws gigapose::Error naming it when it is missing, not VRML 2.0, or outside the subset.
TriangleMesh ReadVrml(const std::string& path);

// The same from text already in memory; `name` is used in messages.
TriangleMesh ParseVrml(const std::string& text, const std::string& name);

}  // namespace gigapose
