#pragma once

// The project's own PLY reader and writer (Assimp is never used for PLY: its binary reader skips a
// first data byte 0x0A, see docs/REFERENCE.md §13).
//
// Reading: formats ascii, binary_little_endian and binary_big_endian. Element "vertex": x/y/z
// (float or double), optional nx/ny/nz, red/green/blue[/alpha] (uchar -> /255, ushort -> /65535,
// float/double taken as [0, 1]), texture coordinates texture_u/texture_v (or s/t, or u/v). Element
// "face": list vertex_indices (or vertex_index) with any integer count and index types; polygons
// are triangulated as fans (v0, vi, vi+1); a MeshLab-style per-corner `list uchar float texcoord`
// (used when the vertices have no texture coordinates) gives every face corner its own vertex.
// Every other element or property is skipped by its size.
// `comment TextureFile <name>` names a texture image relative to the PLY's folder.
// Values are returned in the file's units (no scaling); see mesh_io.h for the unit rule.

#include <cstddef>
#include <string>

#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

struct PlyReadOptions {
  bool load_texture = true;  // read the `comment TextureFile` image (RGB) into materials[0]
  void Check() const {}
};

// Reads a PLY file. Throws gigapose::Error naming the file on a missing, corrupt or truncated file.
// The returned mesh is not Check()ed (a file with 0 faces is returned as such).
TriangleMesh ReadPly(const std::string& path, const PlyReadOptions& options = PlyReadOptions());

// Parses PLY bytes already in memory; `name` is used in error messages and to resolve the texture
// file (relative to its folder). If a texture is named, materials[0].texture_path holds its path
// (the image itself is loaded only if options.load_texture).
TriangleMesh ParsePly(const char* data, size_t size, const std::string& name,
                      const PlyReadOptions& options = PlyReadOptions());

// Serialises a mesh as PLY: float x/y/z, float nx/ny/nz (if normals), uchar red/green/blue (if
// colours), float texture_u/texture_v (if texcoords), `list uchar int vertex_indices` faces.
// `texture_file`, if not empty, is written as `comment TextureFile <texture_file>`.
std::string SerializePly(const TriangleMesh& mesh, bool binary, const std::string& texture_file = "");

// Writes `path` atomically (SerializePly). If a material has a texture and the mesh has texcoords, the
// first such texture is written beside it as <stem>.png and referenced by `comment TextureFile`.
void WritePly(const std::string& path, const TriangleMesh& mesh, bool binary = false);

}  // namespace gigapose
