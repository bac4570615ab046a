#pragma once

// A headless OpenGL 3.3 core context through EGL (no display, no window).
//
// Platforms (docs/REFERENCE.md §13): EGL_PLATFORM_SURFACELESS_MESA (Mesa llvmpipe on a CPU machine), then the
// EGL_EXT_platform_device devices (e.g. NVIDIA on a GPU machine). The context is made current
// without a surface (EGL_KHR_surfaceless_context); all drawing goes into framebuffer objects.
//
// A context is current on one thread at a time; MakeCurrent() binds it to the calling thread.

#include <memory>
#include <string>

namespace gigapose {

enum class EglPlatform {
  kAuto,         // surfaceless first, then each EGL device in order
  kSurfaceless,  // EGL_PLATFORM_SURFACELESS_MESA only
  kDevice,       // EGL_PLATFORM_DEVICE_EXT only (device_index selects one)
};

struct EglOptions {
  EglPlatform platform = EglPlatform::kAuto;
  int device_index = -1;  // for kDevice/kAuto: -1 = the first device that works, else this index only
  int gl_major = 3;       // OpenGL core profile version (GLSL 330 shaders need 3.3)
  int gl_minor = 3;
  void Check() const;
};

class EglContext {
 public:
  // Throws gigapose::Error listing what was tried when no EGL display/device/context is available.
  static std::unique_ptr<EglContext> Create(const EglOptions& options = EglOptions());
  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  // Makes the context current on the calling thread (throws on failure).
  void MakeCurrent();

  // "surfaceless" or "device <i>", and GL_RENDERER / GL_VERSION strings, for logs and benchmarks.
  const std::string& platform_name() const { return platform_name_; }
  const std::string& gl_renderer() const { return gl_renderer_; }
  const std::string& gl_version() const { return gl_version_; }

 private:
  EglContext() = default;
  void* display_ = nullptr;  // EGLDisplay
  void* context_ = nullptr;  // EGLContext
  std::string platform_name_, gl_renderer_, gl_version_;
};

// "EGL_SUCCESS", "EGL_NOT_INITIALIZED", ... for an eglGetError() code.
std::string EglErrorString(int code);

}  // namespace gigapose
