// Fuzz target: the project's VRML reader (mesh/vrml_io.h ParseVrml, what ReadVrml runs on the file's text).
// Besides the error contract (fuzz_common.h), a mesh that is returned must be indexable: every face index in
// [0, vertices), one material index per face in [0, materials), finite vertices.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_common.h"
#include "gigapose/mesh/vrml_io.h"
#include "mesh_check.h"

using namespace gigapose;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool quiet = (fuzz::QuietLogs(), true);
  (void)quiet;
  const std::string name = "fuzz-input.wrl";
  fuzz::ExpectCleanError(name, [&] {
    const TriangleMesh mesh = ParseVrml(std::string(reinterpret_cast<const char*>(data), size), name);
    fuzz::ExpectFaceIndicesInRange(mesh);
    if (mesh.face_materials.size() != mesh.faces.size()) fuzz::Fail("face material count != face count");
    for (int m : mesh.face_materials) {
      if (m < 0 || static_cast<size_t>(m) >= mesh.materials.size()) fuzz::Fail("face material out of range");
    }
    for (const auto& v : mesh.vertices) {
      if (!v.allFinite()) fuzz::Fail("non-finite vertex");
    }
  });
  return 0;
}
