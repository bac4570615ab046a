#pragma once

// Loading and saving meshes, in millimetres.
//
// Formats: PLY (own reader: ASCII, binary little/big endian; vertex normals, colours, texture
// coordinates + `comment TextureFile`), KiCad's VRML 2.0 subset (own reader, vrml_io.h), and through Assimp (run in a forked child process so that
// the Debian build's assert aborts cannot kill the caller): OBJ+MTL with textures, STL, and the other
// Assimp formats. Assimp is never used for PLY (its binary reader skips a first data byte 0x0A).
//
// Unit rule: the project works in mm. BOP models (PLY) and T-LESS CAD models (STL) are in mm;
// YCB google_16k OBJ files are in metres (load them with units = kMetres). With kAuto the file is
// taken as mm (a .wrl file as KiCad's 2.54 mm unit), and a diameter under 1 mm or over 10 m triggers a warning naming this rule.

#include <string>
#include <vector>

#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

enum class MeshUnits { kAuto, kMillimetres, kCentimetres, kMetres };

// "auto", "mm", "cm", "m" (throws on anything else).
MeshUnits ParseMeshUnits(const std::string& text);

struct MeshLoadOptions {
  MeshUnits units = MeshUnits::kAuto;  // see the unit rule above
  bool load_textures = true;           // read texture images referenced by the file
  bool compute_normals_if_missing = true;
  bool use_subprocess_for_assimp = true;  // fork a child for Assimp (keep on except for debugging)
  void Check() const {}
};

// What happened while loading (for messages and the mesh-info command).
struct MeshLoadReport {
  std::string loader;                 // "ply", "vrml" or "assimp"
  double scale = 1;                   // factor applied to the file's coordinates (1 for mm)
  double diameter_mm = 0;             // MeshDiameter of the loaded mesh (after scaling)
  bool normals_computed = false;      // normals were missing and were computed
  std::vector<std::string> warnings;  // the unit-rule warning (texture fall-backs are only logged)
};

// Throws gigapose::Error naming the file: missing, unreadable, corrupt, unsupported, no faces.
// Dispatch by extension (case-insensitive): .ply -> own reader (ply_io.h); .wrl -> own reader (vrml_io.h);
// anything else -> Assimp (assimp_io.h). Scaling: kMetres x1000, kCentimetres x10, kMillimetres x1, kAuto x1
// (x2.54 for .wrl: KiCad's unit).
TriangleMesh LoadMesh(const std::string& path, const MeshLoadOptions& options = MeshLoadOptions());
TriangleMesh LoadMesh(const std::string& path, const MeshLoadOptions& options, MeshLoadReport* report);

// Scale from the given units to mm (kAuto: 1).
double MeshUnitsToMillimetres(MeshUnits units);

// Writes a PLY (ASCII by default; binary little endian if `binary`), with normals, colours and
// texcoords when present (texture written beside it as PNG, referenced by `comment TextureFile`).
void SaveMeshPly(const std::string& path, const TriangleMesh& mesh, bool binary = false);

// Warning text if the diameter (mm) breaks the unit rule, or empty.
std::string UnitRuleWarning(const std::string& path, double diameter_mm);

}  // namespace gigapose
