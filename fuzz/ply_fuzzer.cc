// Fuzz target: the project's PLY reader (mesh/ply_io.h ParsePly, what ReadPly runs on the file's bytes).
// Besides the error contract (fuzz_common.h), a mesh that is returned must be indexable: every face index in
// [0, vertices), per-vertex attributes empty or one per vertex.

#include <cstddef>
#include <cstdint>

#include "fuzz_common.h"
#include "gigapose/mesh/ply_io.h"
#include "mesh_check.h"

using namespace gigapose;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool quiet = (fuzz::QuietLogs(), true);
  (void)quiet;
  const std::string name = "fuzz-input.ply";
  PlyReadOptions options;
  options.load_texture = false;  // a TextureFile line names any path on this machine; the image reader is not ours
  fuzz::ExpectCleanError(name, [&] {
    const TriangleMesh mesh = ParsePly(reinterpret_cast<const char*>(data), size, name, options);
    fuzz::ExpectFaceIndicesInRange(mesh);
    const size_t n = mesh.vertices.size();
    if (!mesh.normals.empty() && mesh.normals.size() != n) fuzz::Fail("normal count != vertex count");
    if (!mesh.colors.empty() && mesh.colors.size() != n) fuzz::Fail("colour count != vertex count");
    if (!mesh.texcoords.empty() && mesh.texcoords.size() != n) fuzz::Fail("texcoord count != vertex count");
  });
  return 0;
}
