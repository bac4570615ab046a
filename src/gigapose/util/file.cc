#include "gigapose/util/file.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include <unistd.h>

#include "gigapose/util/check.h"

namespace gigapose {

namespace fs = std::filesystem;

std::vector<char> ReadBinaryFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary | std::ios::ate);
  GP_CHECK(file.good()) << "cannot open file '" << path << "'" << (FileExists(path) ? "" : " (it does not exist)");
  const std::streamsize size = file.tellg();
  file.seekg(0);
  std::vector<char> bytes(static_cast<size_t>(size));
  GP_CHECK(size == 0 || file.read(bytes.data(), size)) << "cannot read file '" << path << "'";
  return bytes;
}

std::string ReadTextFile(const std::string& path) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  return std::string(bytes.begin(), bytes.end());
}

void WriteBinaryFile(const std::string& path, const void* data, size_t size) {
  // A temporary name per process and thread, so that concurrent writers of one path never share it.
  const std::string tmp = path + ".tmp" + std::to_string(::getpid()) + "_" +
                          std::to_string(std::hash<std::thread::id>()(std::this_thread::get_id()) % 1000000);
  {
    std::ofstream file(tmp, std::ios::binary | std::ios::trunc);
    GP_CHECK(file.good()) << "cannot write file '" << path << "'";
    file.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    GP_CHECK(file.good()) << "error while writing '" << path << "' (disk full?)";
  }
  std::error_code error;
  fs::rename(tmp, path, error);
  GP_CHECK(!error) << "cannot rename '" << tmp << "' to '" << path << "': " << error.message();
}

void WriteTextFile(const std::string& path, const std::string& text) { WriteBinaryFile(path, text.data(), text.size()); }

nlohmann::json ReadJsonFile(const std::string& path) {
  const std::string text = ReadTextFile(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "invalid JSON in '" << path << "': " << e.what();
  }
}

void WriteJsonFile(const std::string& path, const nlohmann::json& json, int indent) {
  WriteTextFile(path, json.dump(indent) + "\n");
}

bool FileExists(const std::string& path) {
  std::error_code error;
  return fs::is_regular_file(path, error);
}

bool DirExists(const std::string& path) {
  std::error_code error;
  return fs::is_directory(path, error);
}

void CreateDirs(const std::string& path) {
  std::error_code error;
  fs::create_directories(path, error);
  GP_CHECK(!error && DirExists(path)) << "cannot create directory '" << path << "'"
                                      << (error ? ": " + error.message() : std::string());
  const std::string probe = JoinPaths(path, ".gigapose_write_probe");
  std::FILE* file = std::fopen(probe.c_str(), "wb");
  GP_CHECK(file != nullptr) << "directory '" << path << "' is not writable";
  std::fclose(file);
  std::remove(probe.c_str());
}

std::string ExpandUser(const std::string& path) {
  if (path != "~" && path.rfind("~/", 0) != 0) return path;
  const char* home = std::getenv("HOME");
  GP_CHECK(home != nullptr) << "cannot expand '" << path << "': HOME is not set";
  return std::string(home) + path.substr(1);
}

std::string JoinPaths(const std::string& a, const std::string& b) { return (fs::path(a) / b).string(); }

std::string HashBytes(const void* data, size_t size) {
  uint64_t hash = 1469598103934665603ull;
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) {
    hash ^= bytes[i];
    hash *= 1099511628211ull;
  }
  char buffer[17];
  std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(hash));
  return buffer;
}

std::string HashFile(const std::string& path) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  return HashBytes(bytes.data(), bytes.size());
}

}  // namespace gigapose
