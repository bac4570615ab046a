#include "gigapose/util/option_registry.h"

#include <set>
#include <type_traits>
#include <sstream>

#include "gigapose/util/check.h"

namespace gigapose {

using nlohmann::json;

namespace {

template <typename T>
OptionRegistry::Entry TypedEntry(const std::string& name, T* field, const std::string& help, const std::string& type) {
  OptionRegistry::Entry e;
  e.name = name;
  e.help = help;
  e.type = type;
  e.get = [field] { return json(*field); };
  e.set = [field, name, type](const json& value) {
    const bool number = value.is_number();
    const bool ok = type == "bool"     ? value.is_boolean()
                    : type == "int"    ? value.is_number_integer()
                    : type == "float"  ? number
                    : type == "string" ? value.is_string()
                                       : value.is_array();
    GP_CHECK(ok) << "option '" << name << "' needs a " << type << ", got " << value.dump();
    if constexpr (std::is_unsigned_v<T> && !std::is_same_v<T, bool>) {
      GP_CHECK(value.get<int64_t>() >= 0) << "option '" << name << "' must be >= 0, got " << value.dump();
    }
    try {
      *field = value.get<T>();
    } catch (const json::exception& ex) {
      GP_THROW() << "option '" << name << "' has the wrong type (" << value.dump() << "): " << ex.what();
    }
  };
  return e;
}

std::vector<std::string> SplitDots(const std::string& name) {
  std::vector<std::string> parts;
  std::stringstream s(name);
  for (std::string p; std::getline(s, p, '.');) parts.push_back(p);
  return parts;
}

void CollectKeys(const json& j, const std::string& prefix, std::vector<std::string>* leaves,
                 std::vector<std::string>* objects) {
  for (const auto& item : j.items()) {
    const std::string name = prefix.empty() ? item.key() : prefix + "." + item.key();
    if (item.value().is_object()) {
      objects->push_back(name);
      CollectKeys(item.value(), name, leaves, objects);
    } else {
      leaves->push_back(name);
    }
  }
}

}  // namespace

void OptionRegistry::AddEntry(Entry entry) {
  GP_CHECK(!Has(entry.name)) << "option '" << entry.name << "' registered twice";
  entries_.push_back(std::move(entry));
}

bool OptionRegistry::Has(const std::string& name) const {
  for (const Entry& e : entries_) {
    if (e.name == name) return true;
  }
  return false;
}

void OptionRegistry::Add(const std::string& n, bool* f, const std::string& h) { AddEntry(TypedEntry(n, f, h, "bool")); }
void OptionRegistry::Add(const std::string& n, int* f, const std::string& h) { AddEntry(TypedEntry(n, f, h, "int")); }
void OptionRegistry::Add(const std::string& n, int64_t* f, const std::string& h) { AddEntry(TypedEntry(n, f, h, "int")); }
void OptionRegistry::Add(const std::string& n, uint64_t* f, const std::string& h) { AddEntry(TypedEntry(n, f, h, "int")); }
void OptionRegistry::Add(const std::string& n, unsigned* f, const std::string& h) { AddEntry(TypedEntry(n, f, h, "int")); }
void OptionRegistry::Add(const std::string& n, double* f, const std::string& h) { AddEntry(TypedEntry(n, f, h, "float")); }
void OptionRegistry::Add(const std::string& n, float* f, const std::string& h) { AddEntry(TypedEntry(n, f, h, "float")); }
void OptionRegistry::Add(const std::string& n, std::string* f, const std::string& h) {
  AddEntry(TypedEntry(n, f, h, "string"));
}
void OptionRegistry::Add(const std::string& n, std::vector<std::string>* f, const std::string& h) {
  AddEntry(TypedEntry(n, f, h, "list"));
}
void OptionRegistry::Add(const std::string& n, std::vector<double>* f, const std::string& h) {
  AddEntry(TypedEntry(n, f, h, "list"));
}
void OptionRegistry::Add(const std::string& n, std::vector<int>* f, const std::string& h) {
  AddEntry(TypedEntry(n, f, h, "list"));
}

void OptionRegistry::Add(const std::string& name, json* field, const std::string& help) {
  Entry e;
  e.name = name;
  e.help = help;
  e.type = "json";
  e.get = [field] { return *field; };
  e.set = [field](const json& value) { *field = value; };
  AddEntry(std::move(e));
}

void OptionRegistry::AddText(const std::string& name, std::function<std::string()> get,
                             std::function<void(const std::string&)> set, const std::string& help) {
  Entry e;
  e.name = name;
  e.help = help;
  e.type = "string";
  e.get = [get] { return json(get()); };
  e.set = [set, name](const json& value) {
    GP_CHECK(value.is_string()) << "option '" << name << "' needs a string, got " << value.dump();
    set(value.get<std::string>());
  };
  AddEntry(std::move(e));
}

json OptionRegistry::ToJson() const {
  json out = json::object();
  for (const Entry& e : entries_) {
    const json value = e.get();
    if (e.type == "json" && value.is_null()) continue;
    json* node = &out;
    const std::vector<std::string> parts = SplitDots(e.name);
    for (size_t k = 0; k + 1 < parts.size(); ++k) node = &(*node)[parts[k]];
    (*node)[parts.back()] = value;
  }
  return out;
}

void OptionRegistry::FromJson(const json& j, const std::string& context) {
  GP_CHECK(j.is_object()) << context << " must be a JSON object, got " << j.dump();
  std::set<std::string> json_entries;
  for (const Entry& e : entries_) {
    if (e.type == "json") json_entries.insert(e.name);
  }
  // A json entry takes its whole subtree; other objects are sections.
  std::vector<std::string> leaves, objects;
  CollectKeys(j, "", &leaves, &objects);
  std::set<std::string> handled;
  for (const std::string& name : objects) {
    if (!json_entries.count(name)) continue;
    bool inside = false;
    for (const std::string& other : json_entries) inside = inside || (name.rfind(other + ".", 0) == 0);
    if (!inside) handled.insert(name);
  }
  for (const Entry& e : entries_) {
    const std::vector<std::string> parts = SplitDots(e.name);
    const json* node = &j;
    for (const std::string& p : parts) {
      if (!node->is_object() || !node->contains(p)) {
        node = nullptr;
        break;
      }
      node = &(*node)[p];
    }
    if (!node) continue;
    try {
      e.set(*node);
    } catch (const Error& ex) {
      GP_THROW() << context << ": " << ex.what();
    }
  }
  for (const std::string& name : leaves) {
    bool known = Has(name);
    for (const std::string& other : json_entries) known = known || name.rfind(other + ".", 0) == 0;
    GP_CHECK(known) << context << ": unknown option '" << name << "'";
  }
  for (const std::string& name : objects) {
    bool known = handled.count(name) > 0;
    for (const Entry& e : entries_) known = known || e.name.rfind(name + ".", 0) == 0;
    for (const std::string& other : json_entries) known = known || name.rfind(other + ".", 0) == 0;
    GP_CHECK(known) << context << ": unknown option section '" << name << "'";
  }
}

void OptionRegistry::Set(const std::string& name, const std::string& text) {
  for (const Entry& e : entries_) {
    if (e.name != name) continue;
    json value;
    if (e.type == "string") {
      value = text;
    } else if (e.type == "list" && !text.empty() && text.front() != '[') {
      value = json::array();
      std::stringstream s(text);
      for (std::string item; std::getline(s, item, ',');) {
        const json parsed = json::parse(item, nullptr, false);
        value.push_back(parsed.is_discarded() || parsed.is_string() ? json(item) : parsed);
      }
    } else {
      value = json::parse(text, nullptr, false);
      GP_CHECK(!value.is_discarded()) << "option --" << name << ": '" << text << "' is not a valid " << e.type;
    }
    e.set(value);
    return;
  }
  GP_THROW() << "unknown option '" << name << "'";
}

}  // namespace gigapose
