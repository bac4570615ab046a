#include "gigapose/exe/model_defaults.h"

#include <cstdlib>
#include <filesystem>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

namespace fs = std::filesystem;

std::string DefaultWeightsDescription() { return "$GIGAPOSE_WEIGHTS, else models/gigapose-lite.gpw of the repo"; }

std::string FindInRepository(const std::string& relative) {
  std::error_code error;
  fs::path dir = fs::read_symlink("/proc/self/exe", error).parent_path();
  for (int up = 0; up < 6 && !dir.empty(); ++up, dir = dir.parent_path()) {
    const fs::path candidate = (dir / relative).lexically_normal();
    if (fs::exists(candidate, error)) return candidate.string();
  }
  return "";
}

std::string DefaultWeightsPath() {
  if (const char* env = std::getenv("GIGAPOSE_WEIGHTS")) {
    GP_CHECK(FileExists(env)) << "GIGAPOSE_WEIGHTS names '" << env << "', which does not exist";
    return env;
  }
  const std::string found = FindInRepository("models/gigapose-lite.gpw");
  if (!found.empty() && fs::is_regular_file(found)) return found;
  GP_THROW() << "no weight file given and no default model found (" << DefaultWeightsDescription()
             << "): pass --weights FILE (e.g. a checkpoint converted with python/convert_checkpoint.py)";
}

}  // namespace gigapose
