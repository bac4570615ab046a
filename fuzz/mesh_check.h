#pragma once

// What a mesh-reader target checks on a mesh the reader returned: every face index is in [0, vertices).

#include <string>

#include "fuzz_common.h"
#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose::fuzz {

inline void ExpectFaceIndicesInRange(const TriangleMesh& mesh) {
  const size_t n = mesh.vertices.size();
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int v = mesh.faces[f][c];
      if (v < 0 || static_cast<size_t>(v) >= n) {
        Fail("face " + std::to_string(f) + " has vertex index " + std::to_string(v) + " outside [0, " +
             std::to_string(n) + ")");
      }
    }
  }
}

}  // namespace gigapose::fuzz
