#include "gigapose/render/renderer.h"

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES
#endif
#include <GL/gl.h>
#include <GL/glext.h>

#include <algorithm>
#include <map>
#include <numeric>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"

namespace gigapose {

void RendererOptions::Check() const {
  GP_CHECK(width > 0 && height > 0) << "RendererOptions: image size must be positive, got " << width << "x" << height;
  GP_CHECK(znear_mm > 0 && zfar_mm > znear_mm)
      << "RendererOptions: need 0 < znear_mm < zfar_mm, got znear " << znear_mm << ", zfar " << zfar_mm;
  GP_CHECK(light_direction.allFinite() && light_direction.norm() > 1e-6f)
      << "RendererOptions.light_direction must be a non-zero vector";
  GP_CHECK(light_intensity >= 0 && ambient >= 0)
      << "RendererOptions: light_intensity and ambient must be >= 0, got " << light_intensity << ", " << ambient;
  GP_CHECK((background_color.array() >= 0).all() && (background_color.array() <= 1).all())
      << "RendererOptions.background_color must be RGB in [0, 1]";
  egl.Check();
}

void RenderRequest::Check() const {
  GP_CHECK(!instance_masks || instance_ids) << "RenderRequest: instance_masks needs instance_ids";
}

cv::Mat RenderResult::ForegroundMask() const {
  GP_CHECK(!instance_ids.empty() || !rgba.empty())
      << "RenderResult::ForegroundMask needs instance_ids or rgba (RenderRequest.instance_ids or .rgba)";
  cv::Mat mask;
  if (!instance_ids.empty()) {
    mask = instance_ids >= 0;
  } else {
    cv::extractChannel(rgba, mask, 3);  // 0 / 255, exactly where instance_ids >= 0
  }
  return mask;
}

Eigen::Matrix4d ClipFromCamera(const CameraIntrinsics& camera, int width, int height, double znear, double zfar) {
  // x_ndc = 2u/W - 1 and y_ndc = 1 - 2v/H, with u = fx X/Z + cx, v = fy Y/Z + cy and w_clip = Z. The
  // viewport maps x_ndc to window x = u and y to window y = H - v, so the pixel centre (i + 0.5) in GL
  // samples u = i + 0.5, and window row r (bottom-up) samples v = H - r - 0.5, i.e. image row H - 1 - r.
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = 2.0 * camera.fx / width;
  p(0, 2) = 2.0 * camera.cx / width - 1.0;
  p(1, 1) = -2.0 * camera.fy / height;
  p(1, 2) = 1.0 - 2.0 * camera.cy / height;
  p(2, 2) = (zfar + znear) / (zfar - znear);
  p(2, 3) = -2.0 * zfar * znear / (zfar - znear);
  p(3, 2) = 1.0;
  return p;
}

namespace {

// The shaders' bodies (after "#version 330 core" and the variant's defines): GP_XYZ writes the object-coordinate
// output, GP_NORMALS computes the normal (its output and SHADED lighting). With both set they are the one
// program every render used before RendererOptions.lean_shaders; without them the unused varyings and the
// normal computation drop out, and the colour and depth expressions stay the same.
const char* kVertexShader = R"(
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec3 a_color;
layout(location = 3) in vec2 a_texcoord;
uniform mat4 u_cam_from_obj;
uniform mat4 u_clip_from_cam;
#if GP_XYZ
out vec3 v_obj;
#endif
out vec3 v_cam;
#if GP_NORMALS
out vec3 v_normal;
#endif
out vec3 v_color;
out vec2 v_texcoord;
void main() {
  vec4 p_cam = u_cam_from_obj * vec4(a_position, 1.0);
#if GP_XYZ
  v_obj = a_position;
#endif
  v_cam = p_cam.xyz;
#if GP_NORMALS
  v_normal = mat3(u_cam_from_obj) * a_normal;
#endif
  v_color = a_color;
  v_texcoord = a_texcoord;
  gl_Position = u_clip_from_cam * p_cam;
}
)";

const char* kFragmentShader = R"(
#if GP_XYZ
in vec3 v_obj;
#endif
in vec3 v_cam;
#if GP_NORMALS
in vec3 v_normal;
#endif
in vec3 v_color;
in vec2 v_texcoord;
uniform int u_color_mode;      // 0 texture, 1 vertex colour, 2 diffuse
uniform vec3 u_diffuse;
uniform sampler2D u_texture;
uniform int u_has_normals;
uniform int u_shaded;
uniform vec3 u_light_direction; // unit, camera frame, direction the light travels
uniform float u_light_intensity;
uniform float u_ambient;
uniform int u_instance;
layout(location = 0) out vec4 o_color;
layout(location = 1) out float o_depth;
layout(location = 2) out int o_instance;
layout(location = 3) out vec4 o_xyz;
layout(location = 4) out vec4 o_normal;
void main() {
  vec3 albedo;
  if (u_color_mode == 0) {
    // Texture rows are uploaded top row first (t = 0), while texcoord v points up: flip v.
    albedo = texture(u_texture, vec2(v_texcoord.x, 1.0 - v_texcoord.y)).rgb;
  } else if (u_color_mode == 1) {
    albedo = v_color;
  } else {
    albedo = u_diffuse;
  }
#if GP_NORMALS
  vec3 n;
  if (u_has_normals != 0 && dot(v_normal, v_normal) > 0.0) {
    n = normalize(v_normal);
  } else {
    n = normalize(cross(dFdx(v_cam), dFdy(v_cam)));
  }
  if (dot(n, v_cam) > 0.0) n = -n;  // face the camera (two-sided)
#endif
  vec3 color = albedo;
#if GP_NORMALS
  if (u_shaded != 0) {
    float lambert = max(dot(n, -u_light_direction), 0.0);
    color = clamp(albedo * (u_ambient + u_light_intensity * lambert), 0.0, 1.0);
  }
#endif
  o_color = vec4(color, 1.0);
  o_depth = v_cam.z;
#if GP_XYZ
  o_xyz = vec4(v_obj, 0.0);
#endif
  o_instance = u_instance;
#if GP_NORMALS
  o_normal = vec4(n, 0.0);
#endif
}
)";

// Compiles `body` as GLSL 330 core with the variant's defines (GP_XYZ, GP_NORMALS = 0 or 1).
GLuint CompileShader(GLenum type, const char* body, bool xyz, bool normals) {
  const std::string header = std::string("#version 330 core\n#define GP_XYZ ") + (xyz ? "1" : "0") +
                             "\n#define GP_NORMALS " + (normals ? "1" : "0") + "\n";
  const char* sources[2] = {header.c_str(), body};
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 2, sources, nullptr);
  glCompileShader(shader);
  GLint ok = 0;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[4096] = {0};
    glGetShaderInfoLog(shader, sizeof(log) - 1, nullptr, log);
    glDeleteShader(shader);
    GP_THROW() << "renderer: shader compilation failed: " << log;
  }
  return shader;
}

void CheckGl(const char* what) {
  const GLenum error = glGetError();
  GP_CHECK(error == GL_NO_ERROR) << "renderer: OpenGL error 0x" << std::hex << error << " during " << what;
}

// Upper-left 3x4 of a rigid transform as a column-major float 4x4.
void ToGl(const Eigen::Matrix4d& m, float out[16]) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) out[c * 4 + r] = static_cast<float>(m(r, c));
}

struct MaterialGroup {
  int first_index = 0;  // into the element buffer
  int count = 0;        // number of indices
  int color_mode = 2;
  Eigen::Vector3f diffuse = Eigen::Vector3f::Constant(0.7f);
  GLuint texture = 0;
};

struct GpuMesh {
  GLuint vao = 0, vbo = 0, ebo = 0;
  bool has_normals = false;
  std::vector<MaterialGroup> groups;
};

void DeleteGpuMesh(GpuMesh& mesh) {
  for (auto& group : mesh.groups)
    if (group.texture) glDeleteTextures(1, &group.texture);
  if (mesh.ebo) glDeleteBuffers(1, &mesh.ebo);
  if (mesh.vbo) glDeleteBuffers(1, &mesh.vbo);
  if (mesh.vao) glDeleteVertexArrays(1, &mesh.vao);
  mesh = GpuMesh();
}

// A linked shader variant and its uniform locations.
struct ShaderProgram {
  GLuint id = 0;
  std::map<std::string, GLint> uniforms;
};

// Links the variant (GP_XYZ = xyz, GP_NORMALS = normals) of the shaders above.
GLuint LinkProgram(bool xyz, bool normals) {
  GLuint vs = CompileShader(GL_VERTEX_SHADER, kVertexShader, xyz, normals);
  GLuint fs = CompileShader(GL_FRAGMENT_SHADER, kFragmentShader, xyz, normals);
  GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096] = {0};
    glGetProgramInfoLog(program, sizeof(log) - 1, nullptr, log);
    glDeleteProgram(program);
    GP_THROW() << "renderer: shader program link failed: " << log;
  }
  CheckGl("shader setup");
  return program;
}

}  // namespace

struct Renderer::Impl {
  // Shader variants by 2 * xyz + normals, linked on first use; [3] (everything) is the default program.
  ShaderProgram programs[4];
  ShaderProgram* program = nullptr;  // the one in use
  GLuint fbo = 0;
  static constexpr int kNumAttachments = 5;  // colour, depth, instance id, xyz, normal
  GLuint color_attachments[kNumAttachments] = {0, 0, 0, 0, 0};
  GLuint depth_buffer = 0;
  int fbo_width = 0, fbo_height = 0;
  std::map<int, GpuMesh> meshes;

  // Makes the variant current (linking it the first time).
  void UseProgram(bool xyz, bool normals) {
    program = &programs[2 * xyz + normals];
    if (!program->id) program->id = LinkProgram(xyz, normals);
    glUseProgram(program->id);
  }

  // Location of a uniform of the current program (-1 if the variant has none: glUniform then ignores it).
  GLint Uniform(const char* name) {
    auto it = program->uniforms.find(name);
    if (it != program->uniforms.end()) return it->second;
    const GLint location = glGetUniformLocation(program->id, name);
    program->uniforms[name] = location;
    return location;
  }

  void DeleteFramebuffer() {
    if (fbo) glDeleteFramebuffers(1, &fbo);
    glDeleteTextures(kNumAttachments, color_attachments);
    if (depth_buffer) glDeleteRenderbuffers(1, &depth_buffer);
    fbo = depth_buffer = 0;
    std::fill(color_attachments, color_attachments + kNumAttachments, 0);
    fbo_width = fbo_height = 0;
  }

  void EnsureFramebuffer(int width, int height) {
    if (fbo && width == fbo_width && height == fbo_height) return;
    DeleteFramebuffer();
    GLint max_size = 0;
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
    GP_CHECK(width <= max_size && height <= max_size)
        << "renderer: image size " << width << "x" << height << " exceeds GL_MAX_RENDERBUFFER_SIZE " << max_size;
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glGenTextures(kNumAttachments, color_attachments);
    const GLenum internal_formats[kNumAttachments] = {GL_RGBA8, GL_R32F, GL_R32I, GL_RGBA32F, GL_RGBA16F};
    const GLenum formats[kNumAttachments] = {GL_RGBA, GL_RED, GL_RED_INTEGER, GL_RGBA, GL_RGBA};
    const GLenum types[kNumAttachments] = {GL_UNSIGNED_BYTE, GL_FLOAT, GL_INT, GL_FLOAT, GL_FLOAT};
    for (int i = 0; i < kNumAttachments; ++i) {
      glBindTexture(GL_TEXTURE_2D, color_attachments[i]);
      glTexImage2D(GL_TEXTURE_2D, 0, internal_formats[i], width, height, 0, formats[i], types[i], nullptr);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
      glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0 + i, GL_TEXTURE_2D, color_attachments[i], 0);
    }
    glGenRenderbuffers(1, &depth_buffer);
    glBindRenderbuffer(GL_RENDERBUFFER, depth_buffer);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_buffer);
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    GP_CHECK(status == GL_FRAMEBUFFER_COMPLETE)
        << "renderer: framebuffer " << width << "x" << height << " is incomplete (status 0x" << std::hex << status
        << ")";
    CheckGl("framebuffer creation");
    fbo_width = width;
    fbo_height = height;
  }

  // Enables the attachments that are read back (unused ones cost fill rate on llvmpipe); `enabled` is indexed
  // like color_attachments (colour, depth, instance id, xyz, normal).
  void SetDrawBuffers(const bool (&enabled)[kNumAttachments]) {
    GLenum buffers[kNumAttachments];
    for (int i = 0; i < kNumAttachments; ++i) buffers[i] = enabled[i] ? GLenum(GL_COLOR_ATTACHMENT0 + i) : GLenum(GL_NONE);
    glDrawBuffers(kNumAttachments, buffers);
  }

  void Clear(const Eigen::Vector3f& background) {
    const GLfloat color[4] = {background.x(), background.y(), background.z(), 0.0f};
    const GLfloat zero[4] = {0, 0, 0, 0};
    const GLint minus_one[4] = {-1, -1, -1, -1};
    const GLfloat far_depth = 1.0f;
    glClearBufferfv(GL_COLOR, 0, color);
    glClearBufferfv(GL_COLOR, 1, zero);
    glClearBufferiv(GL_COLOR, 2, minus_one);
    glClearBufferfv(GL_COLOR, 3, zero);
    glClearBufferfv(GL_COLOR, 4, zero);
    glClearBufferfv(GL_DEPTH, 0, &far_depth);
  }

  void DrawInstance(const GpuMesh& mesh, const Rigid3d& cam_from_obj, int instance_index) {
    float m[16];
    ToGl(cam_from_obj.ToMatrix(), m);
    glUniformMatrix4fv(Uniform("u_cam_from_obj"), 1, GL_FALSE, m);
    glUniform1i(Uniform("u_instance"), instance_index);
    glUniform1i(Uniform("u_has_normals"), mesh.has_normals ? 1 : 0);
    glBindVertexArray(mesh.vao);
    for (const MaterialGroup& group : mesh.groups) {
      glUniform1i(Uniform("u_color_mode"), group.color_mode);
      glUniform3f(Uniform("u_diffuse"), group.diffuse.x(), group.diffuse.y(), group.diffuse.z());
      glActiveTexture(GL_TEXTURE0);
      glBindTexture(GL_TEXTURE_2D, group.texture);
      glDrawElements(GL_TRIANGLES, group.count, GL_UNSIGNED_INT,
                     reinterpret_cast<const void*>(static_cast<size_t>(group.first_index) * sizeof(GLuint)));
    }
    glBindVertexArray(0);
  }

  // Reads a colour attachment into a new image in image row order (row 0 = top). The GL rows go into a
  // scratch buffer kept between calls (one fresh buffer per output instead of two).
  cv::Mat Read(int attachment, int cv_type, GLenum format, GLenum type) {
    cv::Mat& image = scratch[attachment];
    image.create(fbo_height, fbo_width, cv_type);
    glReadBuffer(GL_COLOR_ATTACHMENT0 + attachment);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, fbo_width, fbo_height, format, type, image.data);
    cv::Mat flipped;
    cv::flip(image, flipped, 0);
    return flipped;
  }

  // The requested outputs of the image just drawn (everything but the masks).
  RenderResult ReadOutputs(const RenderRequest& request) {
    RenderResult result;
    if (request.rgb || request.rgba) {
      // GL_RGBA / GL_UNSIGNED_BYTE is the attachment's own layout (a copy, no conversion); alpha is the clear
      // value 0 where nothing is drawn and 1 (255) where a fragment was written, i.e. where instance_ids >= 0.
      cv::Mat rgba = Read(0, CV_8UC4, GL_RGBA, GL_UNSIGNED_BYTE);
      if (request.rgb) cv::cvtColor(rgba, result.rgb, cv::COLOR_RGBA2RGB);
      if (request.rgba) result.rgba = rgba;
    }
    result.depth = Read(1, CV_32FC1, GL_RED, GL_FLOAT);
    if (request.instance_ids) result.instance_ids = Read(2, CV_32SC1, GL_RED_INTEGER, GL_INT);
    if (request.xyz) {
      cv::Mat xyz = Read(3, CV_32FC4, GL_RGBA, GL_FLOAT);
      cv::cvtColor(xyz, result.xyz, cv::COLOR_RGBA2RGB);
    }
    if (request.normals) {
      cv::Mat normals = Read(4, CV_32FC4, GL_RGBA, GL_FLOAT);
      cv::cvtColor(normals, result.normals, cv::COLOR_RGBA2RGB);
    }
    return result;
  }
  cv::Mat scratch[kNumAttachments];
};

Renderer::Renderer(const RendererOptions& options) : options_(options), impl_(new Impl()) {}

std::unique_ptr<Renderer> Renderer::Create(const RendererOptions& options) {
  options.Check();
  std::unique_ptr<Renderer> renderer(new Renderer(options));
  renderer->context_ = EglContext::Create(options.egl);
  renderer->context_->MakeCurrent();
  renderer->impl_->UseProgram(true, true);  // the default program, linked up front (shader errors show here)
  return renderer;
}

Renderer::~Renderer() {
  if (context_) {
    context_->MakeCurrent();
    for (auto& entry : impl_->meshes) DeleteGpuMesh(entry.second);
    impl_->DeleteFramebuffer();
    for (const ShaderProgram& program : impl_->programs)
      if (program.id) glDeleteProgram(program.id);
  }
}

void Renderer::AddMesh(int id, const TriangleMesh& mesh) {
  mesh.Check();
  context_->MakeCurrent();
  RemoveMesh(id);
  const size_t n = mesh.vertices.size();
  const bool has_normals = mesh.HasNormals();
  const bool has_colors = mesh.HasColors();
  const bool has_texcoords = mesh.HasTexcoords();
  constexpr int kStride = 11;  // position 3, normal 3, colour 3, texcoord 2
  std::vector<float> data(n * kStride, 0.0f);
  for (size_t i = 0; i < n; ++i) {
    float* d = &data[i * kStride];
    for (int k = 0; k < 3; ++k) d[k] = mesh.vertices[i][k];
    if (has_normals)
      for (int k = 0; k < 3; ++k) d[3 + k] = mesh.normals[i][k];
    if (has_colors)
      for (int k = 0; k < 3; ++k) d[6 + k] = mesh.colors[i][k];
    if (has_texcoords)
      for (int k = 0; k < 2; ++k) d[9 + k] = mesh.texcoords[i][k];
  }

  // Faces grouped by material.
  const int num_materials = std::max<int>(1, static_cast<int>(mesh.materials.size()));
  std::vector<std::vector<GLuint>> indices_by_material(num_materials);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    int material = mesh.face_materials.empty() ? 0 : mesh.face_materials[f];
    GP_CHECK(material >= 0 && material < num_materials)
        << "renderer: face " << f << " of mesh " << mesh.source_path << " has material index " << material << " but "
        << num_materials << " material(s) exist";
    for (int k = 0; k < 3; ++k) indices_by_material[material].push_back(static_cast<GLuint>(mesh.faces[f][k]));
  }

  GpuMesh gpu;
  gpu.has_normals = has_normals;
  std::vector<GLuint> indices;
  for (int m = 0; m < num_materials; ++m) {
    if (indices_by_material[m].empty()) continue;
    MaterialGroup group;
    group.first_index = static_cast<int>(indices.size());
    group.count = static_cast<int>(indices_by_material[m].size());
    indices.insert(indices.end(), indices_by_material[m].begin(), indices_by_material[m].end());
    const MeshMaterial* material = m < static_cast<int>(mesh.materials.size()) ? &mesh.materials[m] : nullptr;
    if (material) group.diffuse = material->diffuse_color;
    if (material && !material->texture.empty() && has_texcoords) {
      cv::Mat texture = material->texture;
      if (texture.type() == CV_8UC1) cv::merge(std::vector<cv::Mat>{texture, texture, texture}, texture);
      if (texture.type() == CV_8UC4) {
        std::vector<cv::Mat> channels;
        cv::split(texture, channels);
        channels.pop_back();
        cv::merge(channels, texture);
      }
      GP_CHECK(texture.type() == CV_8UC3)
          << "renderer: texture of material '" << material->name << "' (" << material->texture_path
          << ") must be 8-bit RGB, got OpenCV type " << texture.type();
      if (!texture.isContinuous()) texture = texture.clone();
      glGenTextures(1, &group.texture);
      glBindTexture(GL_TEXTURE_2D, group.texture);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, texture.cols, texture.rows, 0, GL_RGB, GL_UNSIGNED_BYTE, texture.data);
      glGenerateMipmap(GL_TEXTURE_2D);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
      group.color_mode = 0;
    } else if (has_colors) {
      group.color_mode = 1;
    } else {
      group.color_mode = 2;
    }
    gpu.groups.push_back(group);
  }

  glGenVertexArrays(1, &gpu.vao);
  glBindVertexArray(gpu.vao);
  glGenBuffers(1, &gpu.vbo);
  glBindBuffer(GL_ARRAY_BUFFER, gpu.vbo);
  glBufferData(GL_ARRAY_BUFFER, data.size() * sizeof(float), data.data(), GL_STATIC_DRAW);
  glGenBuffers(1, &gpu.ebo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, gpu.ebo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, indices.size() * sizeof(GLuint), indices.data(), GL_STATIC_DRAW);
  const int offsets[4] = {0, 3, 6, 9};
  const int sizes[4] = {3, 3, 3, 2};
  for (int a = 0; a < 4; ++a) {
    glEnableVertexAttribArray(a);
    glVertexAttribPointer(a, sizes[a], GL_FLOAT, GL_FALSE, kStride * sizeof(float),
                          reinterpret_cast<const void*>(static_cast<size_t>(offsets[a]) * sizeof(float)));
  }
  glBindVertexArray(0);
  CheckGl("mesh upload");
  impl_->meshes[id] = gpu;
}

void Renderer::RemoveMesh(int id) {
  auto it = impl_->meshes.find(id);
  if (it == impl_->meshes.end()) return;
  context_->MakeCurrent();
  DeleteGpuMesh(it->second);
  impl_->meshes.erase(it);
}

bool Renderer::HasMesh(int id) const { return impl_->meshes.count(id) > 0; }

RenderResult Renderer::Render(const std::vector<RenderInstance>& instances, const CameraIntrinsics& camera,
                              const RenderRequest& request) {
  camera.Check();
  request.Check();
  const int width = camera.width > 0 && camera.height > 0 ? camera.width : options_.width;
  const int height = camera.width > 0 && camera.height > 0 ? camera.height : options_.height;
  for (size_t i = 0; i < instances.size(); ++i) {
    GP_CHECK(HasMesh(instances[i].mesh_id))
        << "renderer: instance " << i << " refers to mesh id " << instances[i].mesh_id << ", which was not added";
    GP_CHECK(instances[i].cam_from_obj.rotation.allFinite() && instances[i].cam_from_obj.translation.allFinite())
        << "renderer: instance " << i << " has a non-finite pose";
  }
  context_->MakeCurrent();
  Impl& impl = *impl_;
  impl.EnsureFramebuffer(width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, impl.fbo);
  glViewport(0, 0, width, height);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glDisable(GL_BLEND);
  glDisable(GL_DITHER);
  glDisable(GL_MULTISAMPLE);
  // The lean variants leave out what this render does not write (RendererOptions.lean_shaders).
  const bool shaded = options_.lighting == Lighting::kShaded;
  if (options_.lean_shaders) {
    impl.UseProgram(request.xyz, request.normals || shaded);
  } else {
    impl.UseProgram(true, true);
  }

  float clip[16];
  ToGl(ClipFromCamera(camera, width, height, options_.znear_mm, options_.zfar_mm), clip);
  glUniformMatrix4fv(impl.Uniform("u_clip_from_cam"), 1, GL_FALSE, clip);
  glUniform1i(impl.Uniform("u_texture"), 0);
  glUniform1i(impl.Uniform("u_shaded"), shaded ? 1 : 0);
  const Eigen::Vector3f light = options_.light_direction.normalized();
  glUniform3f(impl.Uniform("u_light_direction"), light.x(), light.y(), light.z());
  glUniform1f(impl.Uniform("u_light_intensity"), options_.light_intensity);
  glUniform1f(impl.Uniform("u_ambient"), options_.ambient);

  const bool color = request.rgb || request.rgba;
  impl.SetDrawBuffers({color, true, request.instance_ids, request.xyz, request.normals});
  impl.Clear(options_.background_color);
  for (size_t i = 0; i < instances.size(); ++i)
    impl.DrawInstance(impl.meshes.at(instances[i].mesh_id), instances[i].cam_from_obj, static_cast<int>(i));
  CheckGl("rendering");

  RenderResult result = impl.ReadOutputs(request);
  if (request.instance_masks) {
    for (size_t i = 0; i < instances.size(); ++i) result.visible_masks.push_back(result.instance_ids == static_cast<int>(i));
  }
  if (request.full_masks) {
    impl.SetDrawBuffers({false, false, true, false, false});
    for (size_t i = 0; i < instances.size(); ++i) {
      const GLint minus_one[4] = {-1, -1, -1, -1};
      const GLfloat far_depth = 1.0f;
      glClearBufferiv(GL_COLOR, 2, minus_one);
      glClearBufferfv(GL_DEPTH, 0, &far_depth);
      impl.DrawInstance(impl.meshes.at(instances[i].mesh_id), instances[i].cam_from_obj, static_cast<int>(i));
      cv::Mat ids = impl.Read(2, CV_32SC1, GL_RED_INTEGER, GL_INT);
      result.full_masks.push_back(ids == static_cast<int>(i));
    }
  }
  CheckGl("readback");
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  return result;
}

}  // namespace gigapose
