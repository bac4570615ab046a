#include "gigapose/exe/model_defaults.h"

#include <cstdlib>
#include <filesystem>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

namespace fs = std::filesystem;

std::string DefaultWeightsDescription() { return "$GIGAPOSE_WEIGHTS, else models/gigapose-lite.gpw of the repo"; }

std::string DefaultWeightsPath() {
  if (const char* env = std::getenv("GIGAPOSE_WEIGHTS")) {
    GP_CHECK(FileExists(env)) << "GIGAPOSE_WEIGHTS names '" << env << "', which does not exist";
    return env;
  }
  std::error_code error;
  fs::path dir = fs::read_symlink("/proc/self/exe", error).parent_path();
  for (int up = 0; up < 4 && !dir.empty(); ++up, dir = dir.parent_path()) {
    const fs::path candidate = dir / "models" / "gigapose-lite.gpw";
    if (fs::is_regular_file(candidate, error)) return candidate.string();
  }
  GP_THROW() << "no weight file given and no default model found (" << DefaultWeightsDescription()
             << "): pass --weights FILE (e.g. a checkpoint converted with python/convert_checkpoint.py)";
}

}  // namespace gigapose
