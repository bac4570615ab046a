#pragma once

// File-system helpers. Every function throws gigapose::Error naming the path on failure.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace gigapose {

// Reads a whole file into memory.
std::vector<char> ReadBinaryFile(const std::string& path);
std::string ReadTextFile(const std::string& path);
// Writes atomically: to a temporary file beside it (unique per process and thread), then renames, so no partial file is left that looks complete.
void WriteBinaryFile(const std::string& path, const void* data, size_t size);
void WriteTextFile(const std::string& path, const std::string& text);

nlohmann::json ReadJsonFile(const std::string& path);
void WriteJsonFile(const std::string& path, const nlohmann::json& json, int indent = 2);

bool FileExists(const std::string& path);
bool DirExists(const std::string& path);
// Creates the directory and its parents; throws if it cannot be created or is not writable.
void CreateDirs(const std::string& path);
std::string JoinPaths(const std::string& a, const std::string& b);
// "~/x" -> "$HOME/x" (other paths unchanged): for paths in JSON configs.
std::string ExpandUser(const std::string& path);

// FNV-1a 64-bit hash of a file's bytes, as 16 hex digits (used to tie banks to meshes and weights).
std::string HashFile(const std::string& path);
std::string HashBytes(const void* data, size_t size);

}  // namespace gigapose
