#include "voom/viewer/egl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#if defined(__SANITIZE_ADDRESS__)
#define VOOM_PIN_DRI_DRIVERS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VOOM_PIN_DRI_DRIVERS 1
#endif
#endif
#ifdef VOOM_PIN_DRI_DRIVERS
#include <dlfcn.h>
#include <link.h>
#endif

namespace voom::viewer {

namespace {

// Not a platform any EGL implements (EGL platform enums live in 0x31D5..0x34xx);
// eglGetPlatformDisplayEXT answers EGL_BAD_PARAMETER, exactly as a missing platform would.
constexpr EGLenum kBogusPlatform = 0x1234;

std::string EglErrorName(EGLint error) {
  switch (error) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    default: {
      char buf[32];
      std::snprintf(buf, sizeof buf, "EGL error 0x%04x", static_cast<unsigned>(error));
      return buf;
    }
  }
}

bool HasExtension(const char* list, const char* name) {
  if (list == nullptr) return false;
  const size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n) {
    const bool starts = p == list || p[-1] == ' ';
    const bool ends = p[n] == '\0' || p[n] == ' ';
    if (starts && ends) return true;
  }
  return false;
}

// EGL displays are process-wide singletons per (platform, native display): two
// EglContexts on one display must not eglTerminate it under each other's feet.
std::mutex& DisplayMutex() {
  static std::mutex m;
  return m;
}
std::map<EGLDisplay, int>& DisplayRefs() {
  static std::map<EGLDisplay, int> refs;
  return refs;
}

#ifdef VOOM_PIN_DRI_DRIVERS
// ASan builds only. Mesa's DRI driver (kms_swrast_dri.so for llvmpipe) is dlopen'ed by
// eglInitialize and dlclose'd by eglTerminate, leaving 2 x 56 bytes it calloc'ed behind;
// once it is unmapped LeakSanitizer reports them at exit with frames in "<unknown module>"
// (or a module later reported at that address), which no suppression can name. Keeping the
// driver mapped until exit (RTLD_NODELETE) keeps them reachable from its data: no report.
// See .ci/lsan.supp.
void PinDriDrivers() {
  dl_iterate_phdr(
      [](dl_phdr_info* info, size_t, void*) {
        const std::string name = info->dlpi_name != nullptr ? info->dlpi_name : "";
        const std::string suffix = "_dri.so";
        if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
          dlopen(name.c_str(), RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
        return 0;
      },
      nullptr);
}
#else
void PinDriDrivers() {}
#endif

// Initialises `display` (counted); returns false with `why` set on failure.
bool AcquireDisplay(EGLDisplay display, std::string& why) {
  if (display == EGL_NO_DISPLAY) {
    why = "no display (" + EglErrorName(eglGetError()) + ")";
    return false;
  }
  std::lock_guard<std::mutex> lock(DisplayMutex());
  int& refs = DisplayRefs()[display];
  if (refs == 0) {
    EGLint major = 0, minor = 0;
    if (eglInitialize(display, &major, &minor) != EGL_TRUE) {
      why = "eglInitialize failed (" + EglErrorName(eglGetError()) + ")";
      DisplayRefs().erase(display);
      return false;
    }
    PinDriDrivers();
  }
  ++refs;
  return true;
}


void ReleaseDisplay(EGLDisplay display) {
  std::lock_guard<std::mutex> lock(DisplayMutex());
  auto it = DisplayRefs().find(display);
  if (it == DisplayRefs().end()) return;
  if (--it->second == 0) {
    eglTerminate(display);
    DisplayRefs().erase(it);
  }
}

PFNEGLGETPLATFORMDISPLAYEXTPROC GetPlatformDisplayFn(std::string& why) {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!HasExtension(client, "EGL_EXT_platform_base")) {
    why = "EGL_EXT_platform_base is not supported";
    return nullptr;
  }
  auto fn = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (fn == nullptr) why = "eglGetPlatformDisplayEXT not found";
  return fn;
}

EGLDisplay OpenSurfaceless(std::string& why) {
  PFNEGLGETPLATFORMDISPLAYEXTPROC get_display = GetPlatformDisplayFn(why);
  if (get_display == nullptr) return EGL_NO_DISPLAY;
  if (!HasExtension(eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS), "EGL_MESA_platform_surfaceless")) {
    why = "EGL_MESA_platform_surfaceless is not supported";
    return EGL_NO_DISPLAY;
  }
  EGLDisplay display = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  return AcquireDisplay(display, why) ? display : EGL_NO_DISPLAY;
}

EGLDisplay OpenDevice(std::string& why) {
  PFNEGLGETPLATFORMDISPLAYEXTPROC get_display = GetPlatformDisplayFn(why);
  if (get_display == nullptr) return EGL_NO_DISPLAY;
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!HasExtension(client, "EGL_EXT_device_enumeration") || !HasExtension(client, "EGL_EXT_platform_device")) {
    why = "EGL_EXT_device_enumeration / EGL_EXT_platform_device are not supported";
    return EGL_NO_DISPLAY;
  }
  auto query_devices =
      reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  if (query_devices == nullptr) {
    why = "eglQueryDevicesEXT not found";
    return EGL_NO_DISPLAY;
  }
  EGLint count = 0;
  if (query_devices(0, nullptr, &count) != EGL_TRUE || count <= 0) {
    why = "no EGL devices";
    return EGL_NO_DISPLAY;
  }
  std::vector<EGLDeviceEXT> devices(static_cast<size_t>(count));
  query_devices(count, devices.data(), &count);
  std::string reasons;
  for (EGLint i = 0; i < count; ++i) {
    EGLDisplay display = get_display(EGL_PLATFORM_DEVICE_EXT, devices[static_cast<size_t>(i)], nullptr);
    std::string device_why;
    if (AcquireDisplay(display, device_why)) return display;
    reasons += (reasons.empty() ? "" : ", ") + ("device " + std::to_string(i) + ": " + device_why);
  }
  why = "no device initialised (" + reasons + ")";
  return EGL_NO_DISPLAY;
}

EGLDisplay OpenInvalid(std::string& why) {
  PFNEGLGETPLATFORMDISPLAYEXTPROC get_display = GetPlatformDisplayFn(why);
  if (get_display == nullptr) return EGL_NO_DISPLAY;
  EGLDisplay display = get_display(kBogusPlatform, EGL_DEFAULT_DISPLAY, nullptr);
  return AcquireDisplay(display, why) ? display : EGL_NO_DISPLAY;
}

}  // namespace

EglPlatform ParseEglPlatform(const std::string& name) {
  if (name == "auto") return EglPlatform::kAuto;
  if (name == "surfaceless") return EglPlatform::kSurfaceless;
  if (name == "device") return EglPlatform::kDevice;
  if (name == "invalid") return EglPlatform::kInvalid;
  throw ConfigError("unknown EGL platform '" + name + "' (choose auto, surfaceless, device or invalid)");
}

const char* EglPlatformName(EglPlatform platform) {
  switch (platform) {
    case EglPlatform::kAuto: return "auto";
    case EglPlatform::kSurfaceless: return "surfaceless";
    case EglPlatform::kDevice: return "device";
    case EglPlatform::kInvalid: return "invalid";
  }
  return "?";
}

EglContext::EglContext(EglPlatform platform) {
  std::vector<std::pair<EglPlatform, EGLDisplay (*)(std::string&)>> attempts;
  switch (platform) {
    case EglPlatform::kAuto:
      attempts = {{EglPlatform::kSurfaceless, &OpenSurfaceless}, {EglPlatform::kDevice, &OpenDevice}};
      break;
    case EglPlatform::kSurfaceless: attempts = {{platform, &OpenSurfaceless}}; break;
    case EglPlatform::kDevice: attempts = {{platform, &OpenDevice}}; break;
    case EglPlatform::kInvalid: attempts = {{platform, &OpenInvalid}}; break;
  }
  std::string reasons;
  EGLDisplay display = EGL_NO_DISPLAY;
  for (const auto& [candidate, open] : attempts) {
    std::string why;
    display = open(why);
    if (display != EGL_NO_DISPLAY) {
      platform_ = candidate;
      break;
    }
    reasons += (reasons.empty() ? "" : "; ") + std::string(EglPlatformName(candidate)) + ": " + why;
  }
  if (display == EGL_NO_DISPLAY) {
    throw RenderError("EGL unavailable: no display for platform '" + std::string(EglPlatformName(platform)) +
                      "' (" + reasons + ")");
  }
  display_ = display;

  // From here on, failures must give the display reference back.
  auto fail = [this](const std::string& what) {
    const std::string message = what + " (" + EglErrorName(eglGetError()) + ")";
    ReleaseDisplay(static_cast<EGLDisplay>(display_));
    display_ = nullptr;
    throw RenderError("EGL: " + message);
  };

  const char* extensions = eglQueryString(display, EGL_EXTENSIONS);
  if (!HasExtension(extensions, "EGL_KHR_surfaceless_context")) {
    fail("EGL_KHR_surfaceless_context is not supported, cannot render without a surface");
  }
  if (eglBindAPI(EGL_OPENGL_API) != EGL_TRUE) fail("desktop OpenGL is not available through EGL");

  // Rendering goes to our own framebuffer objects, so any config will do; without
  // EGL_KHR_no_config_context we still need one that supports desktop GL.
  EGLConfig config = EGL_NO_CONFIG_KHR;
  if (!HasExtension(extensions, "EGL_KHR_no_config_context")) {
    const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLint num_configs = 0;
    if (eglChooseConfig(display, config_attribs, &config, 1, &num_configs) != EGL_TRUE || num_configs < 1) {
      fail("no EGL config supports desktop OpenGL");
    }
  }
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3,
                                    EGL_CONTEXT_MINOR_VERSION, 3,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                    EGL_NONE};
  EGLContext context = eglCreateContext(display, config, EGL_NO_CONTEXT, context_attribs);
  if (context == EGL_NO_CONTEXT) fail("cannot create an OpenGL 3.3 core context");
  context_ = context;
  if (eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context) != EGL_TRUE) {
    eglDestroyContext(display, context);
    context_ = nullptr;
    fail("cannot make the OpenGL context current");
  }
  const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  renderer_ = renderer ? renderer : "?";
  version_ = version ? version : "?";
}

EglContext::~EglContext() {
  auto display = static_cast<EGLDisplay>(display_);
  if (display == nullptr) return;
  eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  if (context_ != nullptr) eglDestroyContext(display, static_cast<EGLContext>(context_));
  ReleaseDisplay(display);
}

void EglContext::MakeCurrent() const {
  auto display = static_cast<EGLDisplay>(display_);
  if (eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, static_cast<EGLContext>(context_)) != EGL_TRUE) {
    throw RenderError("EGL: cannot make the OpenGL context current (" + EglErrorName(eglGetError()) + ")");
  }
}

}  // namespace voom::viewer
