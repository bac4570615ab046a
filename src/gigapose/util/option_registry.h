#pragma once

// The one binder between option structs, JSON configs and command-line flags.
//
//   OptionRegistry registry;
//   registry.Add("similarity.k", &options.similarity.k, "top-K templates");   // dotted name = JSON nesting
//   registry.FromJson(ReadJsonFile("config.json"), "config.json");           // {"similarity": {"k": 5}}
//   nlohmann::json j = registry.ToJson();                                    // the same nesting, every field
//   registry.Set("similarity.k", "7");                                       // from a flag's text
//
// exe/cli_io.h AddRegistryFlags turns every entry into a `--<name> VALUE` flag whose help shows the default.
// FromJson rejects an unknown key or a wrong type, naming the key and the context; missing keys keep their
// values. A field of type nlohmann::json takes any JSON value (e.g. a network architecture).
// The registry holds pointers: the fields must outlive it.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace gigapose {

class OptionRegistry {
 public:
  struct Entry {
    std::string name;  // "similarity.k"
    std::string help;
    std::string type;  // "bool", "int", "float", "string", "list", "json"
    std::function<nlohmann::json()> get;
    std::function<void(const nlohmann::json&)> set;  // throws on a wrong type
  };

  void Add(const std::string& name, bool* field, const std::string& help);
  void Add(const std::string& name, int* field, const std::string& help);
  void Add(const std::string& name, int64_t* field, const std::string& help);
  void Add(const std::string& name, uint64_t* field, const std::string& help);
  void Add(const std::string& name, unsigned* field, const std::string& help);
  void Add(const std::string& name, double* field, const std::string& help);
  void Add(const std::string& name, float* field, const std::string& help);
  void Add(const std::string& name, std::string* field, const std::string& help);
  void Add(const std::string& name, std::vector<std::string>* field, const std::string& help);
  void Add(const std::string& name, std::vector<double>* field, const std::string& help);
  void Add(const std::string& name, std::vector<int>* field, const std::string& help);
  void Add(const std::string& name, nlohmann::json* field, const std::string& help);
  // An enum or other field with its own text form (e.g. "one" / "kabsch" / "pnp").
  void AddText(const std::string& name, std::function<std::string()> get, std::function<void(const std::string&)> set,
               const std::string& help);

  nlohmann::json ToJson() const;  // nested by the dotted names; json fields that are null are omitted
  void FromJson(const nlohmann::json& json, const std::string& context);
  // Sets one entry from text: JSON when it parses as the entry's type, else the plain string (lists: comma-
  // separated). Throws naming the option for an unknown name or a bad value.
  void Set(const std::string& name, const std::string& text);
  bool Has(const std::string& name) const;
  const std::vector<Entry>& entries() const { return entries_; }

 private:
  void AddEntry(Entry entry);
  std::vector<Entry> entries_;
};

}  // namespace gigapose
