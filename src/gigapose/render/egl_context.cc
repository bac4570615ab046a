#include "gigapose/render/egl_context.h"

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES
#endif
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>

#include <sstream>
#include <vector>

#include "gigapose/util/check.h"
#include "gigapose/util/logging.h"

namespace gigapose {

void EglOptions::Check() const {
  GP_CHECK(device_index >= -1) << "EglOptions.device_index must be -1 (any) or >= 0, got " << device_index;
  GP_CHECK(gl_major > 3 || (gl_major == 3 && gl_minor >= 3))
      << "EglOptions: OpenGL >= 3.3 core is needed, got " << gl_major << "." << gl_minor;
}

std::string EglErrorString(int code) {
  switch (code) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CURRENT_SURFACE: return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_NATIVE_PIXMAP: return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW: return "EGL_BAD_NATIVE_WINDOW";
    case EGL_CONTEXT_LOST: return "EGL_CONTEXT_LOST";
    default: {
      std::ostringstream s;
      s << "EGL error 0x" << std::hex << code;
      return s.str();
    }
  }
}

namespace {

std::string LastEglError() { return EglErrorString(eglGetError()); }

// Initialises `display` and creates a current GL core context on it; on failure appends to `log` and
// returns EGL_NO_CONTEXT. The display is never terminated: EGL displays are shared per process, and
// eglTerminate would invalidate other live contexts on it.
EGLContext TryContext(EGLDisplay display, const EglOptions& options, const std::string& name, std::ostringstream& log) {
  if (display == EGL_NO_DISPLAY) {
    log << "\n  " << name << ": no display (" << LastEglError() << ")";
    return EGL_NO_CONTEXT;
  }
  EGLint major = 0, minor = 0;
  if (!eglInitialize(display, &major, &minor)) {
    log << "\n  " << name << ": eglInitialize failed (" << LastEglError() << ")";
    return EGL_NO_CONTEXT;
  }
  if (!eglBindAPI(EGL_OPENGL_API)) {
    log << "\n  " << name << ": eglBindAPI(EGL_OPENGL_API) failed (" << LastEglError() << ")";
    return EGL_NO_CONTEXT;
  }
  const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint num_configs = 0;
  if (!eglChooseConfig(display, config_attribs, &config, 1, &num_configs) || num_configs < 1) {
    config = nullptr;  // try EGL_KHR_no_config_context below
  }
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION,       options.gl_major,
                                    EGL_CONTEXT_MINOR_VERSION,       options.gl_minor,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                    EGL_NONE};
  EGLContext context = eglCreateContext(display, config, EGL_NO_CONTEXT, context_attribs);
  if (context == EGL_NO_CONTEXT) {
    log << "\n  " << name << ": eglCreateContext(OpenGL " << options.gl_major << "." << options.gl_minor
        << " core) failed (" << LastEglError() << ")";
    return EGL_NO_CONTEXT;
  }
  if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) {
    log << "\n  " << name << ": surfaceless eglMakeCurrent failed (" << LastEglError() << ")";
    eglDestroyContext(display, context);
    return EGL_NO_CONTEXT;
  }
  return context;
}

}  // namespace

std::unique_ptr<EglContext> EglContext::Create(const EglOptions& options) {
  options.Check();
  std::ostringstream log;
  std::unique_ptr<EglContext> result(new EglContext());

  auto finish = [&](EGLDisplay display, EGLContext context, const std::string& name) {
    result->display_ = display;
    result->context_ = context;
    result->platform_name_ = name;
    const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    result->gl_renderer_ = renderer ? renderer : "?";
    result->gl_version_ = version ? version : "?";
    GP_LOG(DEBUG) << "EGL " << name << ": " << result->gl_renderer_ << ", OpenGL " << result->gl_version_;
  };

  if (options.platform == EglPlatform::kAuto || options.platform == EglPlatform::kSurfaceless) {
    EGLDisplay display = eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    EGLContext context = TryContext(display, options, "surfaceless (EGL_PLATFORM_SURFACELESS_MESA)", log);
    if (context != EGL_NO_CONTEXT) {
      finish(display, context, "surfaceless");
      return result;
    }
  }
  if (options.platform == EglPlatform::kAuto || options.platform == EglPlatform::kDevice) {
    auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    if (query_devices == nullptr) {
      log << "\n  device platform: eglQueryDevicesEXT is not available (no EGL_EXT_device_enumeration)";
    } else {
      EGLint num_devices = 0;
      std::vector<EGLDeviceEXT> devices(64);
      if (!query_devices(static_cast<EGLint>(devices.size()), devices.data(), &num_devices)) {
        log << "\n  device platform: eglQueryDevicesEXT failed (" << LastEglError() << ")";
        num_devices = 0;
      }
      if (options.device_index >= num_devices) {
        log << "\n  device platform: EGL device index " << options.device_index << " requested but only "
            << num_devices << " device(s) exist";
      }
      for (int i = 0; i < num_devices; ++i) {
        if (options.device_index >= 0 && i != options.device_index) continue;
        const std::string name = "device " + std::to_string(i);
        EGLDisplay display = eglGetPlatformDisplay(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
        EGLContext context = TryContext(display, options, name + " (EGL_PLATFORM_DEVICE_EXT)", log);
        if (context != EGL_NO_CONTEXT) {
          finish(display, context, name);
          return result;
        }
      }
    }
  }
  GP_THROW() << "no headless OpenGL " << options.gl_major << "." << options.gl_minor
             << " core context could be created through EGL. Tried:" << log.str()
             << "\n(a CPU machine needs Mesa's libegl-mesa0 + libgl1-mesa-dri; a GPU machine needs the vendor EGL "
                "driver, e.g. NVIDIA's libEGL_nvidia)";
  return nullptr;
}

EglContext::~EglContext() {
  if (display_ != nullptr) {
    if (eglGetCurrentContext() == static_cast<EGLContext>(context_)) {
      eglMakeCurrent(static_cast<EGLDisplay>(display_), EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    if (context_ != nullptr) eglDestroyContext(static_cast<EGLDisplay>(display_), static_cast<EGLContext>(context_));
    // eglTerminate is not called: displays are shared per process, and terminating one would break other
    // live contexts on the same display.
  }
}

void EglContext::MakeCurrent() {
  if (eglGetCurrentContext() == static_cast<EGLContext>(context_)) return;
  GP_CHECK(eglMakeCurrent(static_cast<EGLDisplay>(display_), EGL_NO_SURFACE, EGL_NO_SURFACE,
                          static_cast<EGLContext>(context_)))
      << "eglMakeCurrent failed on the " << platform_name_ << " EGL context (" << LastEglError() << ")";
}

}  // namespace gigapose
