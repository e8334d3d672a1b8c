#include "voom/viewer/renderer.h"

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace voom::viewer {

namespace {

// Clip-from-camera for a pinhole, OpenCV pixel convention. GL puts the centre of pixel
// column i at window x = i + 0.5, so u = i needs x_ndc = 2 (u + 0.5) / W - 1; with
// u = fx X/Z + cx that is x_clip = (2 fx / W) X + (2 (cx + 0.5) / W - 1) Z, w_clip = Z.
// y is mapped the same way (not flipped): image row v lands in GL row v, so glReadPixels,
// which starts at GL row 0, returns the image top row first. The mirror this implies only
// reverses triangle winding, and nothing here culls faces.
// Depth: z_ndc = (A Z + B) / Z with z_ndc(near) = -1, z_ndc(far) = 1.
Eigen::Matrix4f PinholeClip(double fx, double fy, double cx, double cy, int width, int height, double n,
                            double f) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Zero();
  m(0, 0) = static_cast<float>(2.0 * fx / width);
  m(0, 2) = static_cast<float>(2.0 * (cx + 0.5) / width - 1.0);
  m(1, 1) = static_cast<float>(2.0 * fy / height);
  m(1, 2) = static_cast<float>(2.0 * (cy + 0.5) / height - 1.0);
  m(2, 2) = static_cast<float>((f + n) / (f - n));
  m(2, 3) = static_cast<float>(-2.0 * f * n / (f - n));
  m(3, 2) = 1.0f;
  return m;
}

const char* kPointVs = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 color;
uniform mat4 clip_from_world;
out vec3 g_color;
void main() {
  gl_Position = clip_from_world * vec4(position, 1.0);
  g_color = color;
})";

// Points become screen-aligned quads rather than GL point sprites: llvmpipe rasterises
// multisampled sprites half a pixel off (and drops 1-pixel sprites between samples),
// while triangles follow the sample rules exactly, so a point lands on its pixel.
const char* kPointGs = R"(#version 330 core
layout(points) in;
layout(triangle_strip, max_vertices = 4) out;
uniform vec2 viewport;
uniform float point_size;
in vec3 g_color[];
out vec3 v_color;
out vec2 v_corner;
void main() {
  vec4 p = gl_in[0].gl_Position;
  if (p.z < -p.w || p.w <= 0.0) return;  // behind the near plane
  vec2 half_ndc = vec2(point_size) / viewport;  // (size / 2) px in NDC units of 2 / viewport
  for (int i = 0; i < 4; ++i) {
    vec2 corner = vec2((i & 1) == 0 ? -1.0 : 1.0, (i & 2) == 0 ? -1.0 : 1.0);
    gl_Position = vec4(p.xy + corner * half_ndc * p.w, p.z, p.w);
    v_color = g_color[0];
    v_corner = corner;
    EmitVertex();
  }
  EndPrimitive();
})";

const char* kPointFs = R"(#version 330 core
in vec3 v_color;
in vec2 v_corner;
uniform float point_size;
out vec4 frag_color;
void main() {
  // Round points: squares look like a grid artefact at large sizes. The half-pixel slack
  // keeps points of one or two pixels whole.
  float r = 0.5 * point_size;
  if (length(v_corner) * r > r + 0.5) discard;
  frag_color = vec4(v_color, 1.0);
})";

const char* kMeshVs = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec3 color;
uniform mat4 clip_from_world;
uniform mat4 world_from_model;
uniform mat3 normal_from_model;
uniform vec3 uniform_color;
uniform bool use_vertex_color;
out vec3 v_normal;
out vec3 v_world;
out vec3 v_color;
void main() {
  vec4 world = world_from_model * vec4(position, 1.0);
  gl_Position = clip_from_world * world;
  v_world = world.xyz;
  v_normal = normal_from_model * normal;
  v_color = use_vertex_color ? color : uniform_color;
})";

const char* kMeshFs = R"(#version 330 core
in vec3 v_normal;
in vec3 v_world;
in vec3 v_color;
uniform vec3 eye_world;
out vec4 frag_color;
void main() {
  // Headlight, two-sided: every surface facing the viewer is lit, whatever its winding.
  vec3 n = normalize(v_normal);
  vec3 l = normalize(eye_world - v_world);
  float diffuse = abs(dot(n, l));
  float specular = pow(diffuse, 40.0);
  frag_color = vec4(v_color * (0.35 + 0.65 * diffuse) + vec3(0.18 * specular), 1.0);
})";

const char* kLineVs = R"(#version 330 core
layout(location = 0) in vec3 position;
uniform mat4 clip_from_world;
uniform mat4 world_from_model;
void main() {
  gl_Position = clip_from_world * (world_from_model * vec4(position, 1.0));
})";

// Core profile has no wide lines, so each segment becomes a screen-space quad. Segments
// are clipped against the near plane first: dividing by a w behind the camera would fold
// the quad across the image.
const char* kLineGs = R"(#version 330 core
layout(lines) in;
layout(triangle_strip, max_vertices = 4) out;
uniform vec2 viewport;
uniform float half_width_px;
void main() {
  vec4 a = gl_in[0].gl_Position;
  vec4 b = gl_in[1].gl_Position;
  float da = a.z + a.w;
  float db = b.z + b.w;
  if (da < 0.0 && db < 0.0) return;
  if (da < 0.0) a = mix(a, b, da / (da - db));
  else if (db < 0.0) b = mix(b, a, db / (db - da));
  vec2 pa = a.xy / a.w * viewport * 0.5;
  vec2 pb = b.xy / b.w * viewport * 0.5;
  vec2 d = pb - pa;
  float len = length(d);
  if (len < 1e-6) return;
  d /= len;
  vec2 side = vec2(-d.y, d.x) * half_width_px;
  vec2 cap = d * half_width_px;  // square caps close the gaps at polyline corners
  vec2 to_ndc = 2.0 / viewport;
  gl_Position = vec4((pa - cap + side) * to_ndc * a.w, a.z, a.w); EmitVertex();
  gl_Position = vec4((pa - cap - side) * to_ndc * a.w, a.z, a.w); EmitVertex();
  gl_Position = vec4((pb + cap + side) * to_ndc * b.w, b.z, b.w); EmitVertex();
  gl_Position = vec4((pb + cap - side) * to_ndc * b.w, b.z, b.w); EmitVertex();
  EndPrimitive();
})";

const char* kLineFs = R"(#version 330 core
uniform vec3 line_color;
out vec4 frag_color;
void main() { frag_color = vec4(line_color, 1.0); })";

GLuint CompileShader(GLenum type, const char* source, const char* name) {
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    char log[2048] = {0};
    glGetShaderInfoLog(shader, sizeof log - 1, nullptr, log);
    glDeleteShader(shader);
    throw RenderError(std::string("OpenGL: shader '") + name + "' does not compile: " + log);
  }
  return shader;
}

GLuint LinkProgram(const char* name, const char* vs, const char* fs, const char* gs = nullptr) {
  GLuint program = glCreateProgram();
  std::vector<GLuint> shaders = {CompileShader(GL_VERTEX_SHADER, vs, name),
                                 CompileShader(GL_FRAGMENT_SHADER, fs, name)};
  if (gs != nullptr) shaders.push_back(CompileShader(GL_GEOMETRY_SHADER, gs, name));
  for (GLuint s : shaders) glAttachShader(program, s);
  glLinkProgram(program);
  for (GLuint s : shaders) glDeleteShader(s);
  GLint ok = GL_FALSE;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (ok != GL_TRUE) {
    char log[2048] = {0};
    glGetProgramInfoLog(program, sizeof log - 1, nullptr, log);
    glDeleteProgram(program);
    throw RenderError(std::string("OpenGL: program '") + name + "' does not link: " + log);
  }
  return program;
}

Eigen::Vector3f ToFloat(const Rgb& c) { return Eigen::Vector3f(c[0], c[1], c[2]) / 255.0f; }

// A vertex array with its buffers; freed by the owner (Impl) while the context lives.
struct GpuMesh {
  GLuint vao = 0;
  std::vector<GLuint> buffers;
  GLsizei count = 0;  // vertices (arrays) or indices (elements)
  bool indexed = false;
};

GLuint UploadAttribute(GpuMesh& mesh, GLuint location, const void* data, size_t bytes, GLint size, GLenum type,
                       bool normalized) {
  GLuint buffer = 0;
  glGenBuffers(1, &buffer);
  mesh.buffers.push_back(buffer);
  glBindBuffer(GL_ARRAY_BUFFER, buffer);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(bytes), data, GL_STATIC_DRAW);
  glEnableVertexAttribArray(location);
  glVertexAttribPointer(location, size, type, normalized ? GL_TRUE : GL_FALSE, 0, nullptr);
  return buffer;
}

void UploadIndices(GpuMesh& mesh, const std::vector<uint32_t>& indices) {
  GLuint buffer = 0;
  glGenBuffers(1, &buffer);
  mesh.buffers.push_back(buffer);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, buffer);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(indices.size() * sizeof(uint32_t)),
               indices.data(), GL_STATIC_DRAW);
  mesh.count = static_cast<GLsizei>(indices.size());
  mesh.indexed = true;
}

GpuMesh NewVao() {
  GpuMesh mesh;
  glGenVertexArrays(1, &mesh.vao);
  glBindVertexArray(mesh.vao);
  return mesh;
}

void FreeMesh(GpuMesh& mesh) {
  if (!mesh.buffers.empty()) glDeleteBuffers(static_cast<GLsizei>(mesh.buffers.size()), mesh.buffers.data());
  if (mesh.vao != 0) glDeleteVertexArrays(1, &mesh.vao);
  mesh = GpuMesh();
}

// Per-vertex normals of a triangle mesh: area-weighted face normals, summed.
std::vector<Eigen::Vector3f> VertexNormals(const TriangleMesh& mesh) {
  std::vector<Eigen::Vector3f> normals(mesh.vertices.size(), Eigen::Vector3f::Zero());
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3f n =
        (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (uint32_t i : t) normals[i] += n;
  }
  for (auto& n : normals) {
    const float len = n.norm();
    n = len > 0 ? Eigen::Vector3f(n / len) : Eigen::Vector3f::UnitZ();
  }
  return normals;
}

}  // namespace

Eigen::Matrix4f ViewCamera::ClipFromCamera() const {
  return PinholeClip(fx, fy, cx, cy, width, height, near_plane, far_plane);
}

Eigen::Vector2d ViewCamera::Project(const Eigen::Vector3d& point_world) const {
  const Eigen::Vector3d p = cam_from_world * point_world;
  return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
}

struct OffscreenRenderer::Impl {
  RendererOptions options;
  std::unique_ptr<EglContext> context;
  int samples = 0;
  GLuint msaa_fbo = 0, msaa_color = 0, msaa_depth = 0;
  GLuint resolve_fbo = 0, resolve_color = 0, resolve_depth = 0;
  GLuint point_program = 0, mesh_program = 0, line_program = 0;

  GpuMesh sphere, sphere_wire, points;
  std::vector<GpuMesh> meshes;       // triangle meshes
  std::vector<GpuMesh> mesh_points;  // vertex-only meshes drawn as points
  std::vector<GpuMesh> lines;
  SceneGeometry scene;  // geometry itself lives on the GPU; this keeps the uniforms' inputs
  bool has_scene = false;

  ~Impl() {
    if (!context) return;
    // GL names belong to this context; another renderer may have made its own current.
    try {
      context->MakeCurrent();
    } catch (const RenderError&) {
      return;  // the context is gone with its objects
    }
    FreeScene();
    FreeMesh(sphere);
    FreeMesh(sphere_wire);
    for (GLuint p : {point_program, mesh_program, line_program}) {
      if (p != 0) glDeleteProgram(p);
    }
    for (GLuint fbo : {msaa_fbo, resolve_fbo}) {
      if (fbo != 0) glDeleteFramebuffers(1, &fbo);
    }
    for (GLuint rb : {msaa_color, msaa_depth, resolve_color, resolve_depth}) {
      if (rb != 0) glDeleteRenderbuffers(1, &rb);
    }
  }

  void FreeScene() {
    FreeMesh(points);
    for (auto* list : {&meshes, &mesh_points, &lines}) {
      for (auto& m : *list) FreeMesh(m);
      list->clear();
    }
    has_scene = false;
  }

  void CreateFramebuffers() {
    GLint max_samples = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    samples = options.samples > 1 ? std::min(options.samples, static_cast<int>(max_samples)) : 0;
    const int w = options.width, h = options.height;
    auto make_fbo = [&](GLuint& fbo, GLuint& color, GLuint& depth, int s) {
      glGenFramebuffers(1, &fbo);
      glBindFramebuffer(GL_FRAMEBUFFER, fbo);
      glGenRenderbuffers(1, &color);
      glBindRenderbuffer(GL_RENDERBUFFER, color);
      glRenderbufferStorageMultisample(GL_RENDERBUFFER, s, GL_RGBA8, w, h);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color);
      glGenRenderbuffers(1, &depth);
      glBindRenderbuffer(GL_RENDERBUFFER, depth);
      glRenderbufferStorageMultisample(GL_RENDERBUFFER, s, GL_DEPTH_COMPONENT24, w, h);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth);
      const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
      if (status != GL_FRAMEBUFFER_COMPLETE) {
        throw RenderError("OpenGL: framebuffer " + std::to_string(w) + "x" + std::to_string(h) + " with " +
                          std::to_string(s) + " samples is incomplete (status " + std::to_string(status) + ")");
      }
    };
    if (samples > 1) make_fbo(msaa_fbo, msaa_color, msaa_depth, samples);
    make_fbo(resolve_fbo, resolve_color, resolve_depth, 0);
  }

  void CreateSphere() {
    // Unit sphere, positions = normals. Slices around z, stacks from pole to pole.
    const int slices = std::max(8, options.sphere_slices), stacks = std::max(4, slices / 2);
    std::vector<Eigen::Vector3f> vertices;
    for (int i = 0; i <= stacks; ++i) {
      const double theta = M_PI * i / stacks;
      for (int j = 0; j <= slices; ++j) {
        const double phi = 2.0 * M_PI * j / slices;
        vertices.emplace_back(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      }
    }
    std::vector<uint32_t> indices;
    auto at = [slices](int i, int j) { return static_cast<uint32_t>(i * (slices + 1) + j); };
    for (int i = 0; i < stacks; ++i) {
      for (int j = 0; j < slices; ++j) {
        indices.insert(indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j), at(i + 1, j + 1),
                                       at(i, j + 1)});
      }
    }
    sphere = NewVao();
    const size_t bytes = vertices.size() * sizeof(Eigen::Vector3f);
    UploadAttribute(sphere, 0, vertices.data(), bytes, 3, GL_FLOAT, false);
    UploadAttribute(sphere, 1, vertices.data(), bytes, 3, GL_FLOAT, false);
    glDisableVertexAttribArray(2);
    UploadIndices(sphere, indices);

    // Wireframe: 12 meridians and 5 parallels, as independent segments.
    std::vector<Eigen::Vector3f> wire;
    const int steps = 64;
    auto add_circle = [&](auto point_at) {
      for (int k = 0; k < steps; ++k) {
        wire.push_back(point_at(2.0 * M_PI * k / steps));
        wire.push_back(point_at(2.0 * M_PI * (k + 1) / steps));
      }
    };
    for (int m = 0; m < 6; ++m) {  // each great circle through the poles gives two meridians
      const double phi = M_PI * m / 6;
      add_circle([phi](double t) {
        return Eigen::Vector3f(std::sin(t) * std::cos(phi), std::sin(t) * std::sin(phi), std::cos(t));
      });
    }
    for (int p = 1; p <= 5; ++p) {
      const double theta = M_PI * p / 6;
      add_circle([theta](double t) {
        return Eigen::Vector3f(std::sin(theta) * std::cos(t), std::sin(theta) * std::sin(t), std::cos(theta));
      });
    }
    sphere_wire = NewVao();
    UploadAttribute(sphere_wire, 0, wire.data(), wire.size() * sizeof(Eigen::Vector3f), 3, GL_FLOAT, false);
    sphere_wire.count = static_cast<GLsizei>(wire.size());
    glBindVertexArray(0);
  }
};

OffscreenRenderer::OffscreenRenderer(const RendererOptions& options) : impl_(std::make_unique<Impl>()) {
  if (options.width < 1 || options.height < 1 || options.width > 16384 || options.height > 16384) {
    throw ConfigError("render size " + std::to_string(options.width) + "x" + std::to_string(options.height) +
                      " is out of range (1..16384)");
  }
  impl_->options = options;
  impl_->context = std::make_unique<EglContext>(options.platform);
  impl_->CreateFramebuffers();
  impl_->point_program = LinkProgram("points", kPointVs, kPointFs, kPointGs);
  impl_->mesh_program = LinkProgram("mesh", kMeshVs, kMeshFs);
  impl_->line_program = LinkProgram("lines", kLineVs, kLineFs, kLineGs);
  impl_->CreateSphere();
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) throw RenderError("OpenGL: set-up failed (GL error " + std::to_string(error) + ")");
}

OffscreenRenderer::~OffscreenRenderer() = default;

int OffscreenRenderer::width() const { return impl_->options.width; }
int OffscreenRenderer::height() const { return impl_->options.height; }
int OffscreenRenderer::samples() const { return impl_->samples; }
const EglContext& OffscreenRenderer::context() const { return *impl_->context; }

void OffscreenRenderer::SetScene(const SceneGeometry& scene) {
  Impl& s = *impl_;
  s.context->MakeCurrent();
  s.FreeScene();
  if (scene.point_colors.size() != scene.points.size()) {
    throw ConfigError("scene: " + std::to_string(scene.points.size()) + " points but " +
                      std::to_string(scene.point_colors.size()) + " colours");
  }
  if (!scene.points.empty()) {
    s.points = NewVao();
    UploadAttribute(s.points, 0, scene.points.data(), scene.points.size() * sizeof(Eigen::Vector3f), 3, GL_FLOAT,
                    false);
    UploadAttribute(s.points, 1, scene.point_colors.data(), scene.point_colors.size() * sizeof(Rgb), 3,
                    GL_UNSIGNED_BYTE, true);
    s.points.count = static_cast<GLsizei>(scene.points.size());
  }
  for (const TriangleMesh& mesh : scene.meshes) {
    if (!mesh.colors.empty() && mesh.colors.size() != mesh.vertices.size()) {
      throw ConfigError("scene: mesh colours do not match its vertices");
    }
    for (const auto& t : mesh.triangles) {
      for (uint32_t i : t) {
        if (i >= mesh.vertices.size()) throw ConfigError("scene: mesh triangle index out of range");
      }
    }
    std::vector<Rgb> colors = mesh.colors;
    if (colors.empty()) colors.assign(mesh.vertices.size(), Rgb{170, 170, 170});
    GpuMesh gpu = NewVao();
    UploadAttribute(gpu, 0, mesh.vertices.data(), mesh.vertices.size() * sizeof(Eigen::Vector3f), 3, GL_FLOAT,
                    false);
    if (mesh.triangles.empty()) {
      UploadAttribute(gpu, 1, colors.data(), colors.size() * sizeof(Rgb), 3, GL_UNSIGNED_BYTE, true);
      gpu.count = static_cast<GLsizei>(mesh.vertices.size());
      s.mesh_points.push_back(gpu);
      continue;
    }
    const std::vector<Eigen::Vector3f> normals = VertexNormals(mesh);
    UploadAttribute(gpu, 1, normals.data(), normals.size() * sizeof(Eigen::Vector3f), 3, GL_FLOAT, false);
    UploadAttribute(gpu, 2, colors.data(), colors.size() * sizeof(Rgb), 3, GL_UNSIGNED_BYTE, true);
    std::vector<uint32_t> indices;
    indices.reserve(mesh.triangles.size() * 3);
    for (const auto& t : mesh.triangles) indices.insert(indices.end(), t.begin(), t.end());
    UploadIndices(gpu, indices);
    s.meshes.push_back(gpu);
  }
  for (const Polyline& line : scene.lines) {
    GpuMesh gpu = NewVao();
    if (!line.vertices.empty()) {
      UploadAttribute(gpu, 0, line.vertices.data(), line.vertices.size() * sizeof(Eigen::Vector3f), 3, GL_FLOAT,
                      false);
    }
    gpu.count = static_cast<GLsizei>(line.vertices.size());
    s.lines.push_back(gpu);
  }
  glBindVertexArray(0);
  s.scene = scene;
  // The big arrays are on the GPU now; only per-draw parameters are needed later.
  s.scene.points.clear();
  s.scene.point_colors.clear();
  for (auto& m : s.scene.meshes) m = TriangleMesh();
  for (auto& l : s.scene.lines) l.vertices.clear();
  s.has_scene = true;
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) throw RenderError("OpenGL: scene upload failed (GL error " + std::to_string(error) + ")");
}

cv::Mat OffscreenRenderer::Render(const ViewCamera& view) {
  Impl& s = *impl_;
  if (view.width != s.options.width || view.height != s.options.height) {
    throw ConfigError("view is " + std::to_string(view.width) + "x" + std::to_string(view.height) +
                      " but the renderer is " + std::to_string(s.options.width) + "x" +
                      std::to_string(s.options.height));
  }
  if (!(view.near_plane > 0) || !(view.far_plane > view.near_plane)) {
    throw ConfigError("view depth range must satisfy 0 < near < far");
  }
  s.context->MakeCurrent();
  const int w = s.options.width, h = s.options.height;
  glBindFramebuffer(GL_FRAMEBUFFER, s.samples > 1 ? s.msaa_fbo : s.resolve_fbo);
  glViewport(0, 0, w, h);
  const Eigen::Vector3f bg = ToFloat(s.scene.background);
  glClearColor(bg.x(), bg.y(), bg.z(), 1.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glEnable(GL_MULTISAMPLE);

  if (s.has_scene) {
    const Eigen::Matrix4f clip_from_world =
        view.ClipFromCamera() * view.cam_from_world.Matrix().cast<float>();
    const Eigen::Vector3f eye_world = view.cam_from_world.Inverse().translation().cast<float>();
    const Eigen::Matrix4f identity = Eigen::Matrix4f::Identity();

    // Points (map points and vertex-only dense clouds).
    glUseProgram(s.point_program);
    glUniformMatrix4fv(glGetUniformLocation(s.point_program, "clip_from_world"), 1, GL_FALSE,
                       clip_from_world.data());
    glUniform1f(glGetUniformLocation(s.point_program, "point_size"), s.scene.point_size_px);
    glUniform2f(glGetUniformLocation(s.point_program, "viewport"), static_cast<float>(w), static_cast<float>(h));
    for (const GpuMesh* m : {&s.points}) {
      if (m->vao == 0) continue;
      glBindVertexArray(m->vao);
      glDrawArrays(GL_POINTS, 0, m->count);
    }
    for (const GpuMesh& m : s.mesh_points) {
      glBindVertexArray(m.vao);
      glDrawArrays(GL_POINTS, 0, m.count);
    }

    // Shaded surfaces.
    glUseProgram(s.mesh_program);
    const GLint loc_clip = glGetUniformLocation(s.mesh_program, "clip_from_world");
    const GLint loc_model = glGetUniformLocation(s.mesh_program, "world_from_model");
    const GLint loc_normal = glGetUniformLocation(s.mesh_program, "normal_from_model");
    const GLint loc_color = glGetUniformLocation(s.mesh_program, "uniform_color");
    const GLint loc_use_vc = glGetUniformLocation(s.mesh_program, "use_vertex_color");
    glUniformMatrix4fv(loc_clip, 1, GL_FALSE, clip_from_world.data());
    glUniform3fv(glGetUniformLocation(s.mesh_program, "eye_world"), 1, eye_world.data());
    glUniformMatrix4fv(loc_model, 1, GL_FALSE, identity.data());
    const Eigen::Matrix3f identity3 = Eigen::Matrix3f::Identity();
    glUniformMatrix3fv(loc_normal, 1, GL_FALSE, identity3.data());
    glUniform1i(loc_use_vc, 1);
    for (const GpuMesh& m : s.meshes) {
      glBindVertexArray(m.vao);
      glDrawElements(GL_TRIANGLES, m.count, GL_UNSIGNED_INT, nullptr);
    }
    if (!s.scene.ellipsoid_wireframe) {
      glUniform1i(loc_use_vc, 0);
      glBindVertexArray(s.sphere.vao);
      for (const EllipsoidInstance& e : s.scene.ellipsoids) {
        // world_from_model = world_from_object * diag(a, b, c); normals transform by its
        // inverse transpose, R diag(1/a, 1/b, 1/c).
        const Eigen::Matrix3d rotation = e.world_from_object.RotationMatrix();
        Eigen::Matrix4f model = Eigen::Matrix4f::Identity();
        model.topLeftCorner<3, 3>() = (rotation * e.axes.asDiagonal()).cast<float>();
        model.topRightCorner<3, 1>() = e.world_from_object.translation().cast<float>();
        const Eigen::Matrix3f normal = (rotation * e.axes.cwiseInverse().asDiagonal()).cast<float>();
        const Eigen::Vector3f color = ToFloat(e.color);
        glUniformMatrix4fv(loc_model, 1, GL_FALSE, model.data());
        glUniformMatrix3fv(loc_normal, 1, GL_FALSE, normal.data());
        glUniform3fv(loc_color, 1, color.data());
        glDrawElements(GL_TRIANGLES, s.sphere.count, GL_UNSIGNED_INT, nullptr);
      }
    }

    // Lines: trajectories, frustums, wireframe ellipsoids.
    glUseProgram(s.line_program);
    const GLint loc_line_model = glGetUniformLocation(s.line_program, "world_from_model");
    const GLint loc_line_color = glGetUniformLocation(s.line_program, "line_color");
    const GLint loc_half_width = glGetUniformLocation(s.line_program, "half_width_px");
    glUniformMatrix4fv(glGetUniformLocation(s.line_program, "clip_from_world"), 1, GL_FALSE,
                       clip_from_world.data());
    glUniform2f(glGetUniformLocation(s.line_program, "viewport"), static_cast<float>(w), static_cast<float>(h));
    glUniformMatrix4fv(loc_line_model, 1, GL_FALSE, identity.data());
    for (size_t i = 0; i < s.lines.size(); ++i) {
      const Polyline& line = s.scene.lines[i];
      if (s.lines[i].count < 2) continue;
      const Eigen::Vector3f color = ToFloat(line.color);
      glUniform3fv(loc_line_color, 1, color.data());
      glUniform1f(loc_half_width, 0.5f * line.width_px);
      glBindVertexArray(s.lines[i].vao);
      glDrawArrays(line.strip ? GL_LINE_STRIP : GL_LINES, 0, s.lines[i].count);
    }
    if (s.scene.ellipsoid_wireframe) {
      glUniform1f(loc_half_width, 0.75f);
      glBindVertexArray(s.sphere_wire.vao);
      for (const EllipsoidInstance& e : s.scene.ellipsoids) {
        Eigen::Matrix4f model = Eigen::Matrix4f::Identity();
        model.topLeftCorner<3, 3>() = (e.world_from_object.RotationMatrix() * e.axes.asDiagonal()).cast<float>();
        model.topRightCorner<3, 1>() = e.world_from_object.translation().cast<float>();
        const Eigen::Vector3f color = ToFloat(e.color) * 0.8f;
        glUniformMatrix4fv(loc_line_model, 1, GL_FALSE, model.data());
        glUniform3fv(loc_line_color, 1, color.data());
        glDrawArrays(GL_LINES, 0, s.sphere_wire.count);
      }
    }
    glBindVertexArray(0);
    glUseProgram(0);
  }

  if (s.samples > 1) {
    glBindFramebuffer(GL_READ_FRAMEBUFFER, s.msaa_fbo);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, s.resolve_fbo);
    glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  }
  glBindFramebuffer(GL_READ_FRAMEBUFFER, s.resolve_fbo);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  cv::Mat image(h, w, CV_8UC3);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, w, h, GL_BGR, GL_UNSIGNED_BYTE, image.data);
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) throw RenderError("OpenGL: rendering failed (GL error " + std::to_string(error) + ")");
  return image;
}

}  // namespace voom::viewer
