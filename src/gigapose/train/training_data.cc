#include "gigapose/train/training_data.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace fs = std::filesystem;

namespace {

constexpr const char* kCorpusFormat = "gigapose-mesh-corpus-v1";

std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "'\\''";
    else out += c;
  }
  return out + "'";
}

void AppendUtf8(uint32_t code, std::string* out) {
  if (code < 0x80) {
    *out += static_cast<char>(code);
  } else if (code < 0x800) {
    *out += static_cast<char>(0xC0 | (code >> 6));
    *out += static_cast<char>(0x80 | (code & 0x3F));
  } else {
    *out += static_cast<char>(0xE0 | (code >> 12));
    *out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
    *out += static_cast<char>(0x80 | (code & 0x3F));
  }
}

std::string Unescape(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    const unsigned char byte = static_cast<unsigned char>(s[i]);
    if (byte >= 0x80) {  // .properties files are ISO-8859-1
      AppendUtf8(byte, &out);
      continue;
    }
    if (s[i] != '\\' || i + 1 >= s.size()) {
      out += s[i];
      continue;
    }
    const char c = s[++i];
    if (c == 'u' && i + 4 < s.size()) {
      const std::string hex = s.substr(i + 1, 4);
      char* end = nullptr;
      const unsigned long code = std::strtoul(hex.c_str(), &end, 16);
      if (hex.size() == 4 && end == hex.c_str() + 4) {
        AppendUtf8(static_cast<uint32_t>(code), &out);
        i += 4;
        continue;
      }
      out += 'u';
    } else if (c == 'n') {
      out += '\n';
    } else if (c == 't') {
      out += '\t';
    } else {
      out += c;  // \: \= \\ \# \!  and anything else
    }
  }
  return out;
}

nlohmann::json EntryToJson(const CorpusEntry& e) {
  return {{"id", e.id},           {"name", e.name},         {"category", e.category},
          {"source", e.source},   {"num_vertices", e.num_vertices}, {"num_faces", e.num_faces},
          {"textured", e.textured}};
}

}  // namespace

void MeshCorpusOptions::Check() const {
  GP_CHECK(!furniture_dir.empty()) << "MeshCorpusOptions.furniture_dir is empty";
  GP_CHECK(diameter_mm > 0) << "MeshCorpusOptions.diameter_mm must be > 0, got " << diameter_mm;
  GP_CHECK(max_texture_size >= 16) << "MeshCorpusOptions.max_texture_size must be >= 16, got " << max_texture_size;
  GP_CHECK(min_vertices >= 0) << "MeshCorpusOptions.min_vertices must be >= 0, got " << min_vertices;
  GP_CHECK(max_meshes >= 0) << "MeshCorpusOptions.max_meshes must be >= 0, got " << max_meshes;
  GP_CHECK(kicad_per_family >= 1) << "MeshCorpusOptions.kicad_per_family must be >= 1, got " << kicad_per_family;
}

std::string MeshCorpusOptions::ResolvedCacheDir() const {
  if (!cache_dir.empty()) return cache_dir;
  const char* home = std::getenv("HOME");
  GP_CHECK(home != nullptr && *home != 0) << "MeshCorpusOptions.cache_dir is empty and $HOME is not set";
  return JoinPaths(home, ".cache/gigapose/corpus");
}

std::string MeshCorpusOptions::Signature() const {
  nlohmann::json j = {{"format", kCorpusFormat},          {"furniture_dir", furniture_dir},
                      {"excluded", excluded_categories},   {"diameter_mm", diameter_mm},
                      {"max_texture_size", max_texture_size}, {"min_vertices", min_vertices},
                      {"max_meshes", max_meshes}};
  if (!kicad_dir.empty()) {  // absent otherwise, so that furniture-only corpora keep their signature
    j["kicad_dir"] = kicad_dir;
    j["kicad_per_family"] = kicad_per_family;
  }
  return j.dump();
}

std::string MeshCorpusReport::BriefReport() const {
  std::ostringstream s;
  int textured = 0;
  for (const CorpusEntry& e : meshes) textured += e.textured;
  s << meshes.size() << " corpus meshes (" << textured << " textured) in " << cache_dir << "; skipped "
    << skipped.size() << " (" << num_excluded_category << " excluded categories, " << num_failed
    << " unloadable)" << (from_cache ? " [cached]" : "") << ", " << FormatDuration(seconds);
  return s.str();
}

std::vector<std::pair<std::string, std::string>> ParseJavaProperties(const std::string& text) {
  std::vector<std::pair<std::string, std::string>> out;
  std::istringstream in(text);
  std::string line, logical;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    size_t start = line.find_first_not_of(" \t\f");
    if (logical.empty()) {
      if (start == std::string::npos || line[start] == '#' || line[start] == '!') continue;
    }
    std::string part = start == std::string::npos ? "" : line.substr(start);
    // A line ending in an odd number of backslashes continues on the next line.
    size_t slashes = 0;
    while (slashes < part.size() && part[part.size() - 1 - slashes] == '\\') ++slashes;
    if (slashes % 2 == 1) {
      logical += part.substr(0, part.size() - 1);
      continue;
    }
    logical += part;
    size_t sep = std::string::npos;
    for (size_t i = 0; i < logical.size(); ++i) {
      if (logical[i] == '\\') {
        ++i;
        continue;
      }
      if (logical[i] == '=' || logical[i] == ':') {
        sep = i;
        break;
      }
    }
    if (sep != std::string::npos) {
      std::string key = logical.substr(0, sep);
      while (!key.empty() && (key.back() == ' ' || key.back() == '\t')) key.pop_back();
      std::string value = logical.substr(sep + 1);
      const size_t v = value.find_first_not_of(" \t\f");
      value = v == std::string::npos ? "" : value.substr(v);
      out.emplace_back(Unescape(key), Unescape(value));
    }
    logical.clear();
  }
  return out;
}

void NormalizeMesh(TriangleMesh* mesh, double diameter_mm) {
  GP_CHECK(mesh != nullptr && !mesh->vertices.empty()) << "NormalizeMesh: empty mesh";
  const Eigen::Vector3f lo = mesh->MinCorner(), hi = mesh->MaxCorner();
  const float diagonal = (hi - lo).norm();
  GP_CHECK(diagonal > 0) << "NormalizeMesh: degenerate mesh '" << mesh->source_path << "' (zero extent)";
  const float scale = static_cast<float>(diameter_mm) / diagonal;
  const Eigen::Vector3f centre = 0.5f * (lo + hi);
  mesh->Transform(scale, -scale * centre);
}

void SaveCorpusMesh(const std::string& dir, const TriangleMesh& mesh) {
  CreateDirs(dir);
  TriangleMesh geometry = mesh;
  geometry.materials.clear();
  geometry.face_materials.clear();
  SaveMeshPly(JoinPaths(dir, "mesh.ply"), geometry, /*binary=*/true);
  nlohmann::json materials = nlohmann::json::array();
  for (size_t i = 0; i < mesh.materials.size(); ++i) {
    const MeshMaterial& m = mesh.materials[i];
    nlohmann::json j = {{"name", m.name}, {"diffuse", {m.diffuse_color.x(), m.diffuse_color.y(), m.diffuse_color.z()}}};
    if (!m.texture.empty()) {
      const std::string file = "texture_" + std::to_string(i) + ".png";
      cv::Mat bgr;
      cv::cvtColor(m.texture, bgr, cv::COLOR_RGB2BGR);
      GP_CHECK(cv::imwrite(JoinPaths(dir, file), bgr)) << "cannot write texture '" << JoinPaths(dir, file) << "'";
      j["texture"] = file;
    }
    materials.push_back(j);
  }
  WriteJsonFile(JoinPaths(dir, "materials.json"),
                {{"num_faces", mesh.faces.size()}, {"face_materials", mesh.face_materials}, {"materials", materials}},
                -1);
}

TriangleMesh LoadCorpusMesh(const std::string& dir) {
  MeshLoadOptions load;
  load.units = MeshUnits::kMillimetres;
  load.load_textures = false;
  TriangleMesh mesh = LoadMesh(JoinPaths(dir, "mesh.ply"), load);
  const std::string json_path = JoinPaths(dir, "materials.json");
  const nlohmann::json j = ReadJsonFile(json_path);
  try {
    GP_CHECK(j.at("num_faces").get<size_t>() == mesh.faces.size())
        << "'" << json_path << "' is for " << j.at("num_faces") << " faces, mesh.ply has " << mesh.faces.size();
    mesh.face_materials = j.at("face_materials").get<std::vector<int>>();
    mesh.materials.clear();
    for (const auto& m : j.at("materials")) {
      MeshMaterial material;
      material.name = m.at("name").get<std::string>();
      const auto d = m.at("diffuse").get<std::vector<float>>();
      GP_CHECK(d.size() == 3) << "'" << json_path << "': diffuse needs 3 values";
      material.diffuse_color = Eigen::Vector3f(d[0], d[1], d[2]);
      if (m.contains("texture")) {
        material.texture_path = JoinPaths(dir, m.at("texture").get<std::string>());
        const cv::Mat bgr = cv::imread(material.texture_path, cv::IMREAD_COLOR);
        GP_CHECK(!bgr.empty()) << "cannot read texture '" << material.texture_path << "'";
        cv::cvtColor(bgr, material.texture, cv::COLOR_BGR2RGB);
      }
      mesh.materials.push_back(std::move(material));
    }
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "malformed '" << json_path << "': " << e.what();
  }
  for (int m : mesh.face_materials) {
    GP_CHECK(m >= 0 && m < static_cast<int>(std::max<size_t>(mesh.materials.size(), 1)))
        << "'" << json_path << "': face material " << m << " out of range";
  }
  mesh.source_path = dir;
  mesh.Check();
  return mesh;
}

MeshCorpusReport ReadMeshCorpus(const std::string& cache_dir) {
  const std::string path = JoinPaths(cache_dir, "corpus.json");
  const nlohmann::json j = ReadJsonFile(path);
  MeshCorpusReport report;
  report.cache_dir = cache_dir;
  report.from_cache = true;
  try {
    GP_CHECK(j.at("format").get<std::string>() == kCorpusFormat) << "'" << path << "' is not a " << kCorpusFormat;
    for (const auto& m : j.at("meshes")) {
      CorpusEntry e;
      e.id = m.at("id").get<std::string>();
      e.name = m.at("name").get<std::string>();
      e.category = m.at("category").get<std::string>();
      e.source = m.at("source").get<std::string>();
      e.num_vertices = m.at("num_vertices").get<int>();
      e.num_faces = m.at("num_faces").get<int>();
      e.textured = m.at("textured").get<bool>();
      e.dir = JoinPaths(JoinPaths(cache_dir, "meshes"), e.id);
      report.meshes.push_back(e);
    }
    report.skipped = j.at("skipped").get<std::vector<std::string>>();
    report.num_excluded_category = j.at("num_excluded_category").get<int>();
    report.num_failed = j.at("num_failed").get<int>();
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "malformed '" << path << "': " << e.what();
  }
  return report;
}

namespace {

// One model of the sources: its library, index in it, name, category, model file and the file's units.
struct CorpusCandidate {
  std::string library, index, name, category, model_path;
  MeshUnits units = MeshUnits::kCentimetres;  // Sweet Home 3D models are in cm (irrelevant once normalised)
};

// kicad_per_family models of each <kicad_dir>/<family>.3dshapes folder, evenly spaced in name order.
std::vector<CorpusCandidate> KicadCandidates(const MeshCorpusOptions& options) {
  GP_CHECK(DirExists(options.kicad_dir)) << "KiCad model directory '" << options.kicad_dir
                                         << "' does not exist (scripts/fetch_kicad.sh extracts it)";
  std::vector<fs::path> families;
  for (const auto& item : fs::directory_iterator(options.kicad_dir)) {
    if (item.is_directory() && item.path().extension() == ".3dshapes") families.push_back(item.path());
  }
  std::sort(families.begin(), families.end());
  GP_CHECK(!families.empty()) << "no *.3dshapes folder in '" << options.kicad_dir << "'";
  std::vector<CorpusCandidate> out;
  for (const fs::path& family : families) {
    std::vector<fs::path> models;
    for (const auto& item : fs::directory_iterator(family)) {
      if (item.path().extension() == ".wrl") models.push_back(item.path());
    }
    std::sort(models.begin(), models.end());
    const int n = static_cast<int>(models.size());
    const int take = std::min(n, options.kicad_per_family);
    for (int k = 0; k < take; ++k) {
      const fs::path& model = models[static_cast<size_t>(k) * n / take];
      CorpusCandidate c;
      c.library = "KiCad_" + family.stem().string();
      c.index = std::to_string(k);
      c.name = model.stem().string();
      c.category = "KiCad " + family.stem().string();
      c.model_path = model.string();
      c.units = MeshUnits::kAuto;  // KiCad's 2.54 mm unit (mesh_io.h)
      out.push_back(c);
    }
  }
  return out;
}

// The models of every .sh3f library of options.furniture_dir (unzipped once into <cache_dir>/raw/), read from their
// PluginFurnitureCatalog.properties, the excluded categories counted and listed in `report`; sorted by library and
// catalogue index, at most options.max_meshes; then the KiCad models (options.kicad_dir).
std::vector<CorpusCandidate> CatalogCandidates(const MeshCorpusOptions& options, const std::string& cache_dir,
                                               MeshCorpusReport* report) {
  GP_CHECK(DirExists(options.furniture_dir))
      << "furniture directory '" << options.furniture_dir
      << "' does not exist (install the Debian package sweethome3d-furniture: scripts/setup.sh)";
  std::vector<fs::path> libraries;
  for (const auto& item : fs::directory_iterator(options.furniture_dir)) {
    if (item.path().extension() == ".sh3f") libraries.push_back(item.path());
  }
  std::sort(libraries.begin(), libraries.end());
  GP_CHECK(!libraries.empty()) << "no .sh3f library in '" << options.furniture_dir << "'";

  std::vector<CorpusCandidate> candidates;
  for (const fs::path& library : libraries) {
    const std::string name = library.stem().string();
    const std::string raw = JoinPaths(JoinPaths(cache_dir, "raw"), name);
    const std::string catalog = JoinPaths(raw, "PluginFurnitureCatalog.properties");
    if (!FileExists(catalog)) {
      CreateDirs(raw);
      const std::string command = "unzip -q -o " + ShellQuote(library.string()) + " -d " + ShellQuote(raw);
      const int rc = std::system(command.c_str());
      GP_CHECK(rc == 0) << "'" << command << "' failed with status " << rc << " (is unzip installed?)";
    }
    GP_CHECK(FileExists(catalog)) << "'" << library.string() << "' has no PluginFurnitureCatalog.properties";
    std::map<std::string, std::map<std::string, std::string>> by_index;  // N -> field -> value
    for (const auto& [key, value] : ParseJavaProperties(ReadTextFile(catalog))) {
      const size_t hash = key.rfind('#');
      if (hash == std::string::npos) continue;
      by_index[key.substr(hash + 1)][key.substr(0, hash)] = value;
    }
    for (auto& [index, fields] : by_index) {
      if (!fields.count("model")) continue;
      std::string model = fields["model"];
      while (!model.empty() && model.front() == '/') model.erase(model.begin());  // zip-root relative
      CorpusCandidate c{name, index, fields["name"], fields["category"], JoinPaths(raw, model)};
      if (std::find(options.excluded_categories.begin(), options.excluded_categories.end(), c.category) !=
          options.excluded_categories.end()) {
        ++report->num_excluded_category;
        report->skipped.push_back(c.model_path + ": excluded category '" + c.category + "'");
        continue;
      }
      candidates.push_back(c);
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](const CorpusCandidate& a, const CorpusCandidate& b) {
    return a.library != b.library ? a.library < b.library : std::stoi(a.index) < std::stoi(b.index);
  });
  if (options.max_meshes > 0 && static_cast<int>(candidates.size()) > options.max_meshes) {
    candidates.resize(options.max_meshes);
  }
  if (!options.kicad_dir.empty()) {
    const std::vector<CorpusCandidate> kicad = KicadCandidates(options);
    candidates.insert(candidates.end(), kicad.begin(), kicad.end());
  }
  return candidates;
}

// Loads one model (cm), normalises it, downsizes its textures, saves it into entry->dir with its info.json and
// fills the entry's counts. Throws gigapose::Error when the model cannot be used.
void ConvertCorpusMesh(const CorpusCandidate& c, const MeshCorpusOptions& options, CorpusEntry* entry) {
  MeshLoadOptions load;
  load.units = c.units;
  TriangleMesh mesh = LoadMesh(c.model_path, load);
  GP_CHECK(static_cast<int>(mesh.vertices.size()) >= options.min_vertices)
      << "only " << mesh.vertices.size() << " vertices (< min_vertices " << options.min_vertices << ")";
  NormalizeMesh(&mesh, options.diameter_mm);
  for (MeshMaterial& m : mesh.materials) {
    if (m.texture.empty()) continue;
    const int longer = std::max(m.texture.cols, m.texture.rows);
    if (longer > options.max_texture_size) {
      const double f = static_cast<double>(options.max_texture_size) / longer;
      cv::resize(m.texture, m.texture, cv::Size(), f, f, cv::INTER_AREA);
    }
  }
  SaveCorpusMesh(entry->dir, mesh);
  entry->num_vertices = static_cast<int>(mesh.vertices.size());
  entry->num_faces = static_cast<int>(mesh.faces.size());
  entry->textured = mesh.HasTexture();
  WriteJsonFile(JoinPaths(entry->dir, "info.json"), {{"signature", options.Signature()},
                                                     {"num_vertices", entry->num_vertices},
                                                     {"num_faces", entry->num_faces},
                                                     {"textured", entry->textured}});
}

}  // namespace

MeshCorpusReport BuildMeshCorpus(const MeshCorpusOptions& options) {
  options.Check();
  Timer timer;
  const std::string cache_dir = options.ResolvedCacheDir();
  const std::string index_path = JoinPaths(cache_dir, "corpus.json");
  if (!options.force && FileExists(index_path)) {
    try {
      const nlohmann::json j = ReadJsonFile(index_path);
      if (j.value("signature", std::string()) == options.Signature()) {
        MeshCorpusReport report = ReadMeshCorpus(cache_dir);
        report.seconds = timer.ElapsedSeconds();
        return report;
      }
      GP_LOG(INFO) << "corpus options changed; rebuilding " << cache_dir;
    } catch (const Error& e) {
      GP_LOG(WARNING) << "rebuilding the corpus: " << e.what();
    }
  }

  MeshCorpusReport report;
  report.cache_dir = cache_dir;
  const std::vector<CorpusCandidate> candidates = CatalogCandidates(options, cache_dir, &report);
  GP_LOG(INFO) << "converting " << candidates.size() << " models into " << cache_dir;

  const std::string meshes_dir = JoinPaths(cache_dir, "meshes");
  ProgressBar bar("converting corpus meshes", static_cast<int>(candidates.size()));
  for (const CorpusCandidate& c : candidates) {
    CorpusEntry entry;
    entry.id = c.library + "_" + c.index;
    entry.name = c.name;
    entry.category = c.category;
    entry.source = c.model_path;
    entry.dir = JoinPaths(meshes_dir, entry.id);
    if (!options.force && FileExists(JoinPaths(entry.dir, "info.json"))) {
      try {  // converted by an earlier, interrupted build with the same options
        const nlohmann::json info = ReadJsonFile(JoinPaths(entry.dir, "info.json"));
        if (info.at("signature").get<std::string>() == options.Signature()) {
          entry.num_vertices = info.at("num_vertices").get<int>();
          entry.num_faces = info.at("num_faces").get<int>();
          entry.textured = info.at("textured").get<bool>();
          report.meshes.push_back(entry);
          bar.Tick();
          continue;
        }
      } catch (const std::exception&) {
      }
    }
    try {
      ConvertCorpusMesh(c, options, &entry);
      report.meshes.push_back(entry);
    } catch (const Error& e) {
      ++report.num_failed;
      report.skipped.push_back(c.model_path + ": " + e.what());
      GP_LOG(WARNING) << "skipping corpus model '" << c.model_path << "': " << e.what();
    }
    bar.Tick();
  }
  bar.Finish();
  GP_CHECK(!report.meshes.empty()) << "no model of '" << options.furniture_dir
                                    << (options.kicad_dir.empty() ? "" : "' or '" + options.kicad_dir)
                                    << "' could be converted";

  nlohmann::json meshes = nlohmann::json::array();
  for (const CorpusEntry& e : report.meshes) meshes.push_back(EntryToJson(e));
  const nlohmann::json index = {{"format", kCorpusFormat},
                                {"signature", options.Signature()},
                                {"meshes", meshes},
                                {"skipped", report.skipped},
                                {"num_excluded_category", report.num_excluded_category},
                                {"num_failed", report.num_failed}};
  // Messages may carry non-UTF-8 bytes (paths inside third-party files): replace them.
  WriteTextFile(index_path, index.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  report.seconds = timer.ElapsedSeconds();
  GP_LOG(INFO) << report.BriefReport();
  for (const std::string& s : report.skipped) {
    if (s.find("excluded category") == std::string::npos) GP_LOG(INFO) << "  skipped: " << s;
  }
  return report;
}

}  // namespace gigapose
