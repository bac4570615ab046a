// Fuzz target: the camera parser of the subcommands (exe/cli_io.h ParseCamera): the input as a JSON file (a BOP
// camera.json, a scene_camera.json, or any JSON with cam_K: example.json), read as FILE and as FILE:0, and,
// when it is a short line of text without ".json", as the spec "fx,fy,cx,cy" itself. A camera that is returned
// has passed CameraIntrinsics::Check (ParseCamera runs it).

#include <cstddef>
#include <cstdint>

#include "fuzz_common.h"
#include "gigapose/exe/cli_io.h"

using namespace gigapose;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::WriteInput("fuzz-camera.json", data, size);
  fuzz::ExpectCleanError(path, [&] { ParseCamera(path); });
  fuzz::ExpectCleanError(path, [&] { ParseCamera(path + ":0", 640, 480); });
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (size < 200 && text.find('\0') == std::string::npos && text.find('\n') == std::string::npos &&
      text.find(".json") == std::string::npos) {
    fuzz::ExpectCleanError(text, [&] { ParseCamera(text); });
  }
  return 0;
}
