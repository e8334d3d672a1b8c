#pragma once
// Headless OpenGL 3.3 core context on a plain EGL display: no X server, no window, no
// environment variables. Mesa's surfaceless platform is tried first, then the device
// platform (EGL_EXT_device_enumeration); the context is made current without a surface
// (EGL_KHR_surfaceless_context), rendering goes into framebuffer objects.
#include <string>

#include "voom/core/error.h"

namespace voom::viewer {

// EGL or OpenGL could not give us what rendering needs (no display, no 3.3 core context,
// incomplete framebuffer, shader compile failure). The message says which step failed.
class RenderError : public Error {
 public:
  using Error::Error;
};

enum class EglPlatform {
  kAuto,         // surfaceless, then device
  kSurfaceless,  // EGL_PLATFORM_SURFACELESS_MESA only
  kDevice,       // EGL_PLATFORM_DEVICE_EXT only (first device that initialises)
  kInvalid,      // a platform enum no EGL implements: simulates "EGL unavailable" in tests
};

// "auto" | "surfaceless" | "device" | "invalid"; throws ConfigError listing the choices.
EglPlatform ParseEglPlatform(const std::string& name);
const char* EglPlatformName(EglPlatform platform);

// Owns an EGL display reference and a current GL context on the creating thread.
// Creation throws RenderError (never aborts) when no display / context can be had.
class EglContext {
 public:
  explicit EglContext(EglPlatform platform = EglPlatform::kAuto);
  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  // Makes the context current on the calling thread (creation already did so once).
  void MakeCurrent() const;

  // Which platform answered, and GL_RENDERER / GL_VERSION strings (for logs).
  EglPlatform platform() const { return platform_; }
  const std::string& renderer() const { return renderer_; }
  const std::string& version() const { return version_; }

 private:
  void* display_ = nullptr;  // EGLDisplay
  void* context_ = nullptr;  // EGLContext
  EglPlatform platform_ = EglPlatform::kAuto;
  std::string renderer_, version_;
};

}  // namespace voom::viewer
