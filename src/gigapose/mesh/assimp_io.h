#pragma once

// Loading OBJ+MTL, STL and the other Assimp formats (never PLY, see ply_io.h).
//
// The Debian Assimp 5.2.5 is a debug-assert build whose failed asserts abort() the process
// (docs/REFERENCE.md §13), so by default the import runs in a forked child process: the
// child loads the scene with aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
// aiProcess_SortByPType (points and lines removed; no ValidateDataStructure, which rejects OBJ `l`
// elements), applies the node transforms, and sends vertices, faces, normals, texcoords, colours,
// per-face material indices and materials (diffuse colour, diffuse texture path) back through a
// pipe. The parent loads the textures (RGB) and builds the TriangleMesh. A child killed by a signal
// gives a gigapose::Error naming the file and the signal.
//
// Texture paths: whitespace trimmed; resolved relative to the model's folder; if that file is
// missing, the basename beside the model file is tried (Sweet Home 3D MTLs hold absolute Windows
// paths); else the material keeps its Kd colour (with a warning). Values in the file's units.

#include <string>

#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

struct AssimpLoadOptions {
  bool load_textures = true;  // read the diffuse texture images
  bool use_subprocess = true;  // fork a child for the import (keep on except for debugging)
  void Check() const {}
};

// Throws gigapose::Error naming the file (missing, unsupported, Assimp error, child killed by a signal).
// The returned mesh is not Check()ed.
TriangleMesh LoadMeshWithAssimp(const std::string& path, const AssimpLoadOptions& options = AssimpLoadOptions());

}  // namespace gigapose
