#include "gigapose/mesh/assimp_io.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <filesystem>

#include <assimp/Importer.hpp>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"

namespace gigapose {
namespace {

constexpr uint32_t kMagic = 0x53415047;  // "GPAS"

// --- Wire format between the child and the parent (host byte order, same binary on both ends).

class Writer {
 public:
  template <typename T>
  void Put(const T& value) {
    const char* p = reinterpret_cast<const char*>(&value);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  void PutString(const std::string& s) {
    Put<uint32_t>(static_cast<uint32_t>(s.size()));
    bytes.insert(bytes.end(), s.begin(), s.end());
  }
  void PutFloats(const float* p, size_t n) {
    const char* c = reinterpret_cast<const char*>(p);
    bytes.insert(bytes.end(), c, c + n * sizeof(float));
  }
  std::vector<char> bytes;
};

class Reader {
 public:
  Reader(const std::vector<char>& bytes, const std::string& path) : bytes_(bytes), path_(path) {}
  template <typename T>
  T Get() {
    Need(sizeof(T));
    T value;
    std::memcpy(&value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  std::string GetString() {
    const uint32_t n = Get<uint32_t>();
    Need(n);
    std::string s(bytes_.data() + pos_, n);
    pos_ += n;
    return s;
  }
  void GetFloats(float* out, size_t n) {
    Need(n * sizeof(float));
    std::memcpy(out, bytes_.data() + pos_, n * sizeof(float));
    pos_ += n * sizeof(float);
  }
  void Need(size_t n) {
    GP_CHECK(n <= bytes_.size() - pos_) << "'" << path_ << "': the Assimp loader sent truncated data";
  }

 private:
  const std::vector<char>& bytes_;
  const std::string& path_;
  size_t pos_ = 0;
};

void SerializeNode(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent, Writer* w,
                   uint32_t* mesh_count) {
  const aiMatrix4x4 global = parent * node->mTransformation;
  aiMatrix3x3 normal_matrix(global);
  normal_matrix.Inverse().Transpose();
  for (unsigned int i = 0; i < node->mNumMeshes; ++i) {
    const aiMesh* mesh = scene->mMeshes[node->mMeshes[i]];
    uint32_t triangles = 0;
    for (unsigned int f = 0; f < mesh->mNumFaces; ++f) triangles += mesh->mFaces[f].mNumIndices == 3;
    if (triangles == 0 || mesh->mNumVertices == 0) continue;
    ++*mesh_count;
    w->Put<uint32_t>(mesh->mMaterialIndex);
    w->Put<uint32_t>(mesh->mNumVertices);
    const bool normals = mesh->HasNormals();
    const bool uv = mesh->HasTextureCoords(0);
    const bool colors = mesh->HasVertexColors(0);
    w->Put<uint8_t>(normals);
    w->Put<uint8_t>(uv);
    w->Put<uint8_t>(colors);
    for (unsigned int v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D p = global * mesh->mVertices[v];
      const float xyz[3] = {p.x, p.y, p.z};
      w->PutFloats(xyz, 3);
    }
    if (normals) {
      for (unsigned int v = 0; v < mesh->mNumVertices; ++v) {
        aiVector3D n = normal_matrix * mesh->mNormals[v];
        n.Normalize();
        const float xyz[3] = {n.x, n.y, n.z};
        w->PutFloats(xyz, 3);
      }
    }
    if (uv) {
      for (unsigned int v = 0; v < mesh->mNumVertices; ++v) {
        const float st[2] = {mesh->mTextureCoords[0][v].x, mesh->mTextureCoords[0][v].y};
        w->PutFloats(st, 2);
      }
    }
    if (colors) {
      for (unsigned int v = 0; v < mesh->mNumVertices; ++v) {
        const aiColor4D& c = mesh->mColors[0][v];
        const float rgb[3] = {c.r, c.g, c.b};
        w->PutFloats(rgb, 3);
      }
    }
    w->Put<uint32_t>(triangles);
    for (unsigned int f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;
      for (int k = 0; k < 3; ++k) w->Put<uint32_t>(face.mIndices[k]);
    }
  }
  for (unsigned int c = 0; c < node->mNumChildren; ++c) SerializeNode(scene, node->mChildren[c], global, w, mesh_count);
}

// Loads with Assimp and serialises. Returns false and sets *error on failure.
bool ImportAndSerialize(const std::string& path, std::vector<char>* out, std::string* error) {
  Assimp::Importer importer;
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_SortByPType);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    *error = importer.GetErrorString();
    if (error->empty()) *error = "no scene";
    return false;
  }
  Writer w;
  w.Put<uint32_t>(kMagic);
  w.Put<uint32_t>(scene->mNumMaterials);
  for (unsigned int m = 0; m < scene->mNumMaterials; ++m) {
    const aiMaterial* material = scene->mMaterials[m];
    aiString name;
    material->Get(AI_MATKEY_NAME, name);
    w.PutString(name.C_Str());
    aiColor4D diffuse(0.7f, 0.7f, 0.7f, 1.0f);
    const bool has_diffuse = material->Get(AI_MATKEY_COLOR_DIFFUSE, diffuse) == AI_SUCCESS;
    w.Put<uint8_t>(has_diffuse);
    const float rgb[3] = {diffuse.r, diffuse.g, diffuse.b};
    w.PutFloats(rgb, 3);
    aiString texture;
    std::string texture_path;
    if (material->GetTextureCount(aiTextureType_DIFFUSE) > 0 &&
        material->GetTexture(aiTextureType_DIFFUSE, 0, &texture) == AI_SUCCESS) {
      texture_path.assign(texture.data, texture.length);
    }
    w.PutString(texture_path);
  }
  const size_t mesh_count_at = w.bytes.size();
  w.Put<uint32_t>(0);
  uint32_t mesh_count = 0;
  SerializeNode(scene, scene->mRootNode, aiMatrix4x4(), &w, &mesh_count);
  std::memcpy(w.bytes.data() + mesh_count_at, &mesh_count, sizeof(mesh_count));
  *out = std::move(w.bytes);
  return true;
}

bool WriteAll(int fd, const char* p, size_t n) {
  while (n > 0) {
    const ssize_t k = ::write(fd, p, n);
    if (k < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += k;
    n -= static_cast<size_t>(k);
  }
  return true;
}

// Runs ImportAndSerialize in a forked child; the reply is a status byte (0 = ok, 1 = error message).
std::vector<char> ImportInChild(const std::string& path) {
  int fds[2];
  GP_CHECK(::pipe2(fds, O_CLOEXEC) == 0) << "'" << path << "': cannot create a pipe for the Assimp loader: "
                                          << std::strerror(errno);
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    GP_THROW() << "'" << path << "': cannot fork the Assimp loader: " << std::strerror(errno);
  }
  if (pid == 0) {
    ::close(fds[0]);
    std::vector<char> payload;
    std::string error;
    bool ok = false;
    try {
      ok = ImportAndSerialize(path, &payload, &error);
    } catch (const std::exception& e) {
      error = e.what();
    } catch (...) {
      error = "unknown exception";
    }
    const char status = ok ? 0 : 1;
    bool written = WriteAll(fds[1], &status, 1);
    if (ok) written = written && WriteAll(fds[1], payload.data(), payload.size());
    else written = written && WriteAll(fds[1], error.data(), error.size());
    ::close(fds[1]);
    ::_exit(written ? 0 : 3);
  }
  ::close(fds[1]);
  std::vector<char> reply;
  char buffer[1 << 16];
  while (true) {
    const ssize_t k = ::read(fds[0], buffer, sizeof(buffer));
    if (k < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (k == 0) break;
    reply.insert(reply.end(), buffer, buffer + k);
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) GP_THROW() << "'" << path << "': waitpid on the Assimp loader failed: " << std::strerror(errno);
  }
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    GP_THROW() << "'" << path << "': the Assimp loader (child process) was killed by signal " << sig << " ("
               << strsignal(sig) << "); the file is probably corrupt or hits an Assimp assert";
  }
  GP_CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0 && !reply.empty())
      << "'" << path << "': the Assimp loader (child process) failed with exit status " << WEXITSTATUS(status);
  return reply;
}

std::string Trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && (std::isspace(static_cast<unsigned char>(s[b])) || s[b] == '\0')) ++b;
  while (e > b && (std::isspace(static_cast<unsigned char>(s[e - 1])) || s[e - 1] == '\0')) --e;
  return s.substr(b, e - b);
}

// Resolves a texture path as written in the file (see the header). Empty if not found.
std::string ResolveTexturePath(const std::string& model_path, const std::string& raw) {
  namespace fs = std::filesystem;
  const std::string texture = Trim(raw);
  if (texture.empty()) return "";
  const fs::path dir = fs::path(model_path).parent_path();
  std::string normalised = texture;
  const fs::path as_written(normalised);
  const fs::path candidate = as_written.is_absolute() ? as_written : dir / as_written;
  if (fs::is_regular_file(candidate)) return candidate.string();
  // Basename, splitting on both separators (Windows paths).
  const size_t slash = texture.find_last_of("/\\");
  const std::string base = slash == std::string::npos ? texture : texture.substr(slash + 1);
  if (!base.empty()) {
    const fs::path beside = dir / base;
    if (fs::is_regular_file(beside)) return beside.string();
  }
  return "";
}

// One material of the loader's stream: name, diffuse colour, and its texture resolved beside the model (and read
// when options.load_textures); embedded and missing textures fall back to the diffuse colour with a warning.
MeshMaterial ReadMaterial(Reader& r, const std::string& path, const AssimpLoadOptions& options) {
  MeshMaterial material;
  material.name = r.GetString();
  r.Get<uint8_t>();
  float rgb[3];
  r.GetFloats(rgb, 3);
  material.diffuse_color = Eigen::Vector3f(rgb[0], rgb[1], rgb[2]);
  const std::string raw_texture = Trim(r.GetString());
  if (!raw_texture.empty()) {
    if (raw_texture[0] == '*') {
      GP_LOG(WARNING) << "'" << path << "' material '" << material.name
                      << "': embedded textures are not supported; using its diffuse colour";
    } else {
      const std::string resolved = ResolveTexturePath(path, raw_texture);
      if (resolved.empty()) {
        GP_LOG(WARNING) << "'" << path << "' material '" << material.name << "': texture '" << raw_texture
                        << "' not found (nor its basename beside the model); using the Kd colour";
      } else {
        material.texture_path = resolved;
        if (options.load_textures) {
          const cv::Mat bgr = cv::imread(resolved, cv::IMREAD_COLOR);
          if (bgr.empty()) {
            GP_LOG(WARNING) << "'" << path << "' material '" << material.name << "': texture '" << resolved
                            << "' is unreadable; using the Kd colour";
          } else {
            cv::cvtColor(bgr, material.texture, cv::COLOR_BGR2RGB);
          }
        }
      }
    }
  }
  return material;
}

TriangleMesh Deserialize(const std::vector<char>& bytes, const std::string& path, const AssimpLoadOptions& options) {
  Reader r(bytes, path);
  GP_CHECK(r.Get<uint32_t>() == kMagic) << "'" << path << "': the Assimp loader sent malformed data";
  TriangleMesh mesh;
  mesh.source_path = path;
  const uint32_t num_materials = r.Get<uint32_t>();
  r.Need(num_materials);  // at least one byte per material: rejects absurd counts
  for (uint32_t m = 0; m < num_materials; ++m) {
    mesh.materials.push_back(ReadMaterial(r, path, options));
  }

  struct Part {
    uint32_t material = 0;
    std::vector<Eigen::Vector3f> vertices, normals, colors;
    std::vector<Eigen::Vector2f> texcoords;
    std::vector<Eigen::Vector3i> faces;
  };
  const uint32_t num_meshes = r.Get<uint32_t>();
  r.Need(num_meshes);
  std::vector<Part> parts(num_meshes);
  bool all_normals = true, any_uv = false, any_colors = false;
  for (Part& part : parts) {
    part.material = r.Get<uint32_t>();
    const uint32_t nv = r.Get<uint32_t>();
    const bool normals = r.Get<uint8_t>(), uv = r.Get<uint8_t>(), colors = r.Get<uint8_t>();
    r.Need(static_cast<size_t>(nv) * 12);
    part.vertices.resize(nv);
    r.GetFloats(part.vertices.empty() ? nullptr : part.vertices[0].data(), 3 * static_cast<size_t>(nv));
    if (normals) {
      part.normals.resize(nv);
      r.GetFloats(part.normals[0].data(), 3 * static_cast<size_t>(nv));
    }
    if (uv) {
      part.texcoords.resize(nv);
      r.GetFloats(part.texcoords[0].data(), 2 * static_cast<size_t>(nv));
    }
    if (colors) {
      part.colors.resize(nv);
      r.GetFloats(part.colors[0].data(), 3 * static_cast<size_t>(nv));
    }
    const uint32_t nf = r.Get<uint32_t>();
    r.Need(static_cast<size_t>(nf) * 12);
    part.faces.resize(nf);
    for (uint32_t f = 0; f < nf; ++f) {
      for (int k = 0; k < 3; ++k) {
        const uint32_t index = r.Get<uint32_t>();
        GP_CHECK(index < nv) << "'" << path << "': face " << f << " has vertex index " << index << " >= " << nv;
        part.faces[f][k] = static_cast<int>(index);
      }
    }
    GP_CHECK(part.material < num_materials || num_materials == 0)
        << "'" << path << "': a mesh uses material " << part.material << " of " << num_materials;
    all_normals = all_normals && normals;
    any_uv = any_uv || uv;
    any_colors = any_colors || colors;
  }
  // Keep only the materials some part uses (Assimp's OBJ reader adds an unused "DefaultMaterial").
  if (!mesh.materials.empty()) {
    std::vector<int> remap(mesh.materials.size(), -1);
    std::vector<MeshMaterial> used;
    for (Part& part : parts) {
      if (remap[part.material] < 0) {
        remap[part.material] = static_cast<int>(used.size());
        used.push_back(mesh.materials[part.material]);
      }
      part.material = static_cast<uint32_t>(remap[part.material]);
    }
    mesh.materials = std::move(used);
  }
  // Merge the parts into one mesh.
  const bool multi_material = mesh.materials.size() > 1;
  for (const Part& part : parts) {
    const int base = static_cast<int>(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), part.vertices.begin(), part.vertices.end());
    if (all_normals) mesh.normals.insert(mesh.normals.end(), part.normals.begin(), part.normals.end());
    if (any_uv) {
      if (part.texcoords.empty()) mesh.texcoords.resize(mesh.vertices.size(), Eigen::Vector2f::Zero());
      else mesh.texcoords.insert(mesh.texcoords.end(), part.texcoords.begin(), part.texcoords.end());
    }
    if (any_colors) {
      const Eigen::Vector3f fill = part.material < mesh.materials.size() ? mesh.materials[part.material].diffuse_color
                                                                        : Eigen::Vector3f(0.7f, 0.7f, 0.7f);
      if (part.colors.empty()) mesh.colors.resize(mesh.vertices.size(), fill);
      else mesh.colors.insert(mesh.colors.end(), part.colors.begin(), part.colors.end());
    }
    for (const Eigen::Vector3i& f : part.faces) {
      mesh.faces.emplace_back(f + Eigen::Vector3i::Constant(base));
      if (multi_material) mesh.face_materials.push_back(static_cast<int>(part.material));
    }
  }
  return mesh;
}

}  // namespace

TriangleMesh LoadMeshWithAssimp(const std::string& path, const AssimpLoadOptions& options) {
  options.Check();
  GP_CHECK(FileExists(path)) << "mesh file '" << path << "' does not exist";
  std::vector<char> payload;
  if (options.use_subprocess) {
    std::vector<char> reply = ImportInChild(path);
    if (reply[0] != 0) {
      GP_THROW() << "'" << path << "': Assimp cannot load it: " << std::string(reply.begin() + 1, reply.end());
    }
    payload.assign(reply.begin() + 1, reply.end());
  } else {
    std::string error;
    GP_CHECK(ImportAndSerialize(path, &payload, &error)) << "'" << path << "': Assimp cannot load it: " << error;
  }
  return Deserialize(payload, path, options);
}

}  // namespace gigapose
