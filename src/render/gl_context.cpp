// EGL needs no X server only through Mesa's surfaceless platform: plain
// eglGetDisplay(EGL_DEFAULT_DISPLAY) fails headless (FACTS §7). MuJoCo renders
// into its own framebuffer object, so neither backend needs a window surface;
// OSMesa still wants a colour buffer bound, a small one does.
//
// Why the libraries are opened at run time instead of linked: MuJoCo 2.2.2
// resolves GL entry points once per process, with the first of
// eglGetProcAddress / OSMesaGetProcAddress / glXGetProcAddressARB it finds in
// the global symbol scope. Were libEGL linked, an OSMesa context would get
// EGL's dispatch stubs and mjr_makeContext would fail ("gladLoadGL error").
// So a backend's library is opened RTLD_LOCAL, probed (display, config,
// context, make-current), and only promoted to the global scope once it
// works; a failed EGL probe is closed again before OSMesa is tried. For the
// same reason one process uses one backend: the first Renderer fixes it.
#include "gl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/osmesa.h>
#include <dlfcn.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <vector>

namespace clap::render::detail {
namespace {

// A shared library opened privately; promote() puts its symbols in the
// global scope (where MuJoCo's loader looks) and keeps it loaded for good.
class Library {
 public:
  explicit Library(const char* soname) : soname_(soname) {
    handle_ = dlopen(soname, RTLD_NOW | RTLD_LOCAL);
    if (handle_ == nullptr) throw std::runtime_error(std::string("cannot open ") + dlerror());
  }
  ~Library() {
    if (handle_ && !promoted_) dlclose(handle_);
  }
  Library(const Library&) = delete;
  Library& operator=(const Library&) = delete;

  template <typename Fn>
  Fn symbol(const char* name) const {
    void* p = dlsym(handle_, name);
    if (p == nullptr) throw std::runtime_error(std::string(soname_) + " has no " + name);
    return reinterpret_cast<Fn>(p);
  }
  void promote() {
    if (dlopen(soname_, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL) == nullptr) {
      throw std::runtime_error(std::string("cannot make ") + soname_ + " global: " + dlerror());
    }
    promoted_ = true;
  }

 private:
  const char* soname_;
  void* handle_ = nullptr;
  bool promoted_ = false;
};

// The EGL entry points used here, from the run-time opened libEGL.
struct EglApi {
  explicit EglApi(const Library& lib)
      : GetError(lib.symbol<PFNEGLGETERRORPROC>("eglGetError")),
        QueryString(lib.symbol<PFNEGLQUERYSTRINGPROC>("eglQueryString")),
        GetProcAddress(lib.symbol<PFNEGLGETPROCADDRESSPROC>("eglGetProcAddress")),
        Initialize(lib.symbol<PFNEGLINITIALIZEPROC>("eglInitialize")),
        Terminate(lib.symbol<PFNEGLTERMINATEPROC>("eglTerminate")),
        ChooseConfig(lib.symbol<PFNEGLCHOOSECONFIGPROC>("eglChooseConfig")),
        BindAPI(lib.symbol<PFNEGLBINDAPIPROC>("eglBindAPI")),
        CreateContext(lib.symbol<PFNEGLCREATECONTEXTPROC>("eglCreateContext")),
        DestroyContext(lib.symbol<PFNEGLDESTROYCONTEXTPROC>("eglDestroyContext")),
        MakeCurrent(lib.symbol<PFNEGLMAKECURRENTPROC>("eglMakeCurrent")),
        GetCurrentContext(lib.symbol<PFNEGLGETCURRENTCONTEXTPROC>("eglGetCurrentContext")) {}
  PFNEGLGETERRORPROC GetError;
  PFNEGLQUERYSTRINGPROC QueryString;
  PFNEGLGETPROCADDRESSPROC GetProcAddress;
  PFNEGLINITIALIZEPROC Initialize;
  PFNEGLTERMINATEPROC Terminate;
  PFNEGLCHOOSECONFIGPROC ChooseConfig;
  PFNEGLBINDAPIPROC BindAPI;
  PFNEGLCREATECONTEXTPROC CreateContext;
  PFNEGLDESTROYCONTEXTPROC DestroyContext;
  PFNEGLMAKECURRENTPROC MakeCurrent;
  PFNEGLGETCURRENTCONTEXTPROC GetCurrentContext;
};

struct OsMesaApi {
  explicit OsMesaApi(const Library& lib)
      : CreateContextAttribs(lib.symbol<decltype(&OSMesaCreateContextAttribs)>(
            "OSMesaCreateContextAttribs")),
        CreateContextExt(lib.symbol<decltype(&OSMesaCreateContextExt)>("OSMesaCreateContextExt")),
        DestroyContext(lib.symbol<decltype(&OSMesaDestroyContext)>("OSMesaDestroyContext")),
        MakeCurrent(lib.symbol<decltype(&OSMesaMakeCurrent)>("OSMesaMakeCurrent")),
        GetCurrentContext(
            lib.symbol<decltype(&OSMesaGetCurrentContext)>("OSMesaGetCurrentContext")),
        GetProcAddress(lib.symbol<decltype(&OSMesaGetProcAddress)>("OSMesaGetProcAddress")) {}
  decltype(&OSMesaCreateContextAttribs) CreateContextAttribs;
  decltype(&OSMesaCreateContextExt) CreateContextExt;
  decltype(&OSMesaDestroyContext) DestroyContext;
  decltype(&OSMesaMakeCurrent) MakeCurrent;
  decltype(&OSMesaGetCurrentContext) GetCurrentContext;
  decltype(&OSMesaGetProcAddress) GetProcAddress;
};

// Process-wide state: the backend the first Renderer chose, and the EGL
// display (eglTerminate would destroy every context on it, so it is
// terminated with the last EGL context only).
std::mutex g_mutex;
std::string g_backend;  // "" until a context was made
std::unique_ptr<Library> g_egl_lib, g_osmesa_lib;
std::unique_ptr<EglApi> g_egl;
std::unique_ptr<OsMesaApi> g_osmesa;
int g_egl_users = 0;
EGLDisplay g_egl_display = EGL_NO_DISPLAY;
std::string g_egl_platform;  // "surfaceless" or "device N", for diagnostics

std::string egl_error(const char* what) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s failed (EGL error 0x%04x)", what,
                static_cast<unsigned>(g_egl->GetError()));
  return buf;
}

class EglContext final : public GlContext {
 public:
  // Caller holds g_mutex and has loaded g_egl.
  EglContext() {
    if (g_egl_display == EGL_NO_DISPLAY) open_display();
    EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
                               EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                               EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8,
                               EGL_ALPHA_SIZE, 8, EGL_DEPTH_SIZE, 24, EGL_STENCIL_SIZE, 8,
                               EGL_NONE};
    EGLConfig config = nullptr;
    EGLint n = 0;
    if (!g_egl->ChooseConfig(g_egl_display, config_attribs, &config, 1, &n) || n < 1) {
      fail(egl_error("eglChooseConfig (PBUFFER, OpenGL, RGBA8, D24S8)"));
    }
    if (!g_egl->BindAPI(EGL_OPENGL_API)) fail(egl_error("eglBindAPI(EGL_OPENGL_API)"));
    context_ = g_egl->CreateContext(g_egl_display, config, EGL_NO_CONTEXT, nullptr);
    if (context_ == EGL_NO_CONTEXT) fail(egl_error("eglCreateContext"));
    ++g_egl_users;
    if (!g_egl->MakeCurrent(g_egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
      std::string msg = egl_error("eglMakeCurrent (surfaceless)");
      destroy();
      fail(msg);
    }
  }

  ~EglContext() override {
    std::lock_guard lock(g_mutex);
    destroy();
  }

  void make_current() override {
    if (g_egl->GetCurrentContext() == context_) return;
    g_egl->BindAPI(EGL_OPENGL_API);
    if (!g_egl->MakeCurrent(g_egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
      throw std::runtime_error(egl_error("eglMakeCurrent"));
    }
  }
  std::string backend() const override { return "egl"; }
  std::string platform() const override { return g_egl_platform; }
  void* proc_address(const char* name) const override {
    return reinterpret_cast<void*>(g_egl->GetProcAddress(name));
  }

 private:
  // Mesa's surfaceless platform first (FACTS §7); else the device platform
  // (EGL_EXT_platform_device: NVIDIA's EGL has no surfaceless platform), on
  // device CLAP_EGL_DEVICE (default 0). CLAP_EGL_PLATFORM = "surfaceless" |
  // "device" picks one, e.g. the GPU on a machine that has both vendors.
  static void open_display() {
    const char* ext = g_egl->QueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    const std::string client_ext = ext ? ext : "";
    const auto has = [&](const char* name) {
      return (" " + client_ext + " ").find(std::string(" ") + name + " ") != std::string::npos;
    };
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        g_egl->GetProcAddress("eglGetPlatformDisplayEXT"));
    if (get_platform_display == nullptr) throw std::runtime_error("no eglGetPlatformDisplayEXT");
    const char* forced = std::getenv("CLAP_EGL_PLATFORM");  // checked in make_headless_context
    const std::string platform = forced ? forced : "";
    std::string errors;
    if ((platform.empty() || platform == "surfaceless") && has("EGL_MESA_platform_surfaceless")) {
      if (try_initialize(get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY,
                                              nullptr),
                         "surfaceless", errors)) {
        return;
      }
    }
    if ((platform.empty() || platform == "device") && has("EGL_EXT_platform_device")) {
      auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(
          g_egl->GetProcAddress("eglQueryDevicesEXT"));
      EGLDeviceEXT devices[16];
      EGLint count = 0;
      if (query_devices == nullptr || !query_devices(16, devices, &count) || count < 1) {
        errors += "no EGL devices; ";
      } else {
        const char* index_env = std::getenv("CLAP_EGL_DEVICE");
        const int index = index_env ? std::atoi(index_env) : 0;
        if (index < 0 || index >= count) {
          throw std::runtime_error("CLAP_EGL_DEVICE=" + std::string(index_env) + " but there are " +
                                   std::to_string(count) + " EGL devices");
        }
        if (try_initialize(get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[index], nullptr),
                           "device " + std::to_string(index), errors)) {
          return;
        }
      }
    }
    throw std::runtime_error(errors.empty() ? "neither EGL_MESA_platform_surfaceless nor "
                                              "EGL_EXT_platform_device"
                                            : errors);
  }
  static bool try_initialize(EGLDisplay display, const std::string& what, std::string& errors) {
    EGLint major = 0, minor = 0;
    if (display == EGL_NO_DISPLAY) {
      errors += egl_error(("eglGetPlatformDisplayEXT(" + what + ")").c_str()) + "; ";
      return false;
    }
    if (!g_egl->Initialize(display, &major, &minor)) {
      errors += egl_error(("eglInitialize(" + what + ")").c_str()) + "; ";
      return false;
    }
    g_egl_display = display;
    g_egl_platform = what;
    return true;
  }
  [[noreturn]] static void fail(const std::string& msg) {
    release_display();
    throw std::runtime_error(msg);
  }
  static void release_display() {
    if (g_egl_users == 0 && g_egl_display != EGL_NO_DISPLAY) {
      g_egl->Terminate(g_egl_display);
      g_egl_display = EGL_NO_DISPLAY;
    }
  }
  void destroy() {
    if (g_egl->GetCurrentContext() == context_) {
      g_egl->MakeCurrent(g_egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    g_egl->DestroyContext(g_egl_display, context_);
    --g_egl_users;
    release_display();
  }

  EGLContext context_ = EGL_NO_CONTEXT;
};

class OsMesaContext final : public GlContext {
 public:
  // Caller holds g_mutex and has loaded g_osmesa.
  OsMesaContext() : buffer_(kSide * kSide * 4) {
    // MuJoCo's renderer uses the fixed-function pipeline: a compatibility profile.
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24,
                           OSMESA_STENCIL_BITS, 8, OSMESA_PROFILE, OSMESA_COMPAT_PROFILE,
                           0};
    context_ = g_osmesa->CreateContextAttribs(attribs, nullptr);
    if (context_ == nullptr) context_ = g_osmesa->CreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
    if (context_ == nullptr) throw std::runtime_error("OSMesaCreateContext failed");
    if (!g_osmesa->MakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, kSide, kSide)) {
      g_osmesa->DestroyContext(context_);
      throw std::runtime_error("OSMesaMakeCurrent failed");
    }
  }
  ~OsMesaContext() override {
    if (g_osmesa->GetCurrentContext() == context_) {
      g_osmesa->MakeCurrent(nullptr, nullptr, 0, 0, 0);
    }
    g_osmesa->DestroyContext(context_);
  }
  void make_current() override {
    if (g_osmesa->GetCurrentContext() == context_) return;
    if (!g_osmesa->MakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, kSide, kSide)) {
      throw std::runtime_error("OSMesaMakeCurrent failed");
    }
  }
  std::string backend() const override { return "osmesa"; }
  std::string platform() const override { return "osmesa"; }
  void* proc_address(const char* name) const override {
    return reinterpret_cast<void*>(g_osmesa->GetProcAddress(name));
  }

 private:
  static constexpr int kSide = 16;  // the window buffer; MuJoCo draws into its own FBO
  OSMesaContext context_ = nullptr;
  std::vector<unsigned char> buffer_;
};

// Opens `soname` privately, makes a context with Api/Context, and on success
// promotes the library; on failure closes it again. Caller holds g_mutex.
template <typename Api, typename Context>
std::unique_ptr<GlContext> probe(const char* soname, std::unique_ptr<Library>& lib,
                                 std::unique_ptr<Api>& api) {
  if (!lib) {
    auto opened = std::make_unique<Library>(soname);
    auto loaded = std::make_unique<Api>(*opened);
    lib = std::move(opened);
    api = std::move(loaded);
  }
  try {
    auto context = std::make_unique<Context>();
    lib->promote();
    return context;
  } catch (...) {
    if (g_backend.empty()) {  // never made a context: forget the library
      api.reset();
      lib.reset();
    }
    throw;
  }
}

}  // namespace

std::unique_ptr<GlContext> make_headless_context() {
  const char* forced = std::getenv("CLAP_GL");
  std::string choice = forced ? forced : "";
  if (!choice.empty() && choice != "egl" && choice != "osmesa") {
    throw std::runtime_error("CLAP_GL must be \"egl\" or \"osmesa\", not \"" + choice + "\"");
  }
  if (const char* p = std::getenv("CLAP_EGL_PLATFORM");
      p && std::strcmp(p, "surfaceless") != 0 && std::strcmp(p, "device") != 0) {
    throw std::runtime_error(std::string("CLAP_EGL_PLATFORM must be \"surfaceless\" or \"device\", not \"") +
                             p + "\"");
  }
  std::lock_guard lock(g_mutex);
  if (!g_backend.empty()) {
    // MuJoCo bound its GL entry points to this backend for the process.
    if (!choice.empty() && choice != g_backend) {
      throw std::runtime_error("CLAP_GL=" + choice + " but this process already renders with " +
                               g_backend + " (one backend per process)");
    }
    choice = g_backend;
  }
  std::string errors;
  if (choice.empty() || choice == "egl") {
    try {
      auto context = probe<EglApi, EglContext>("libEGL.so.1", g_egl_lib, g_egl);
      g_backend = "egl";
      return context;
    } catch (const std::exception& e) {
      errors += std::string("EGL: ") + e.what();
    }
  }
  if (choice.empty() || choice == "osmesa") {
    try {
      auto context = probe<OsMesaApi, OsMesaContext>("libOSMesa.so.8", g_osmesa_lib, g_osmesa);
      g_backend = "osmesa";
      return context;
    } catch (const std::exception& e) {
      errors += std::string(errors.empty() ? "" : "; ") + "OSMesa: " + e.what();
    }
  }
  throw std::runtime_error("no headless OpenGL context: " + errors);
}

}  // namespace clap::render::detail
