#include "gigapose/mesh/model_info.h"

#include <nlohmann/json.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

std::map<int, ModelInfo> ReadModelsInfo(const std::string& path) {
  const nlohmann::json json = ReadJsonFile(path);
  GP_CHECK(json.is_object()) << "'" << path << "' is not a BOP models_info.json (expected an object keyed by obj_id)";
  std::map<int, ModelInfo> infos;
  for (const auto& [key, entry] : json.items()) {
    int obj_id = 0;
    try {
      obj_id = std::stoi(key);
    } catch (const std::exception&) {
      GP_THROW() << "'" << path << "': key '" << key << "' is not an integer obj_id";
    }
    try {
      ModelInfo info;
      info.diameter = entry.at("diameter").get<double>();
      GP_CHECK(info.diameter > 0) << "'" << path << "' obj " << obj_id << ": diameter must be positive, got "
                                  << info.diameter;
      if (entry.contains("min_x")) {
        info.min = {entry.at("min_x").get<double>(), entry.at("min_y").get<double>(), entry.at("min_z").get<double>()};
        info.size = {entry.at("size_x").get<double>(), entry.at("size_y").get<double>(),
                     entry.at("size_z").get<double>()};
      }
      if (entry.contains("symmetries_discrete")) {
        for (const auto& values : entry.at("symmetries_discrete")) {
          GP_CHECK(values.size() == 16) << "'" << path << "' obj " << obj_id
                                        << ": a discrete symmetry needs 16 values, got " << values.size();
          Eigen::Matrix4d m;
          for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = values[i].get<double>();
          info.symmetries_discrete.push_back(m);
        }
      }
      if (entry.contains("symmetries_continuous")) {
        for (const auto& sym : entry.at("symmetries_continuous")) {
          ContinuousSymmetry c;
          for (int i = 0; i < 3; ++i) {
            c.axis[i] = sym.at("axis")[i].get<double>();
            c.offset[i] = sym.at("offset")[i].get<double>();
          }
          info.symmetries_continuous.push_back(c);
        }
      }
      infos[obj_id] = info;
    } catch (const nlohmann::json::exception& e) {
      GP_THROW() << "'" << path << "' obj " << obj_id << ": malformed entry: " << e.what();
    }
  }
  return infos;
}

void WriteModelsInfo(const std::string& path, const std::map<int, ModelInfo>& infos) {
  nlohmann::json json = nlohmann::json::object();
  for (const auto& [obj_id, info] : infos) {
    nlohmann::json entry;
    entry["diameter"] = info.diameter;
    entry["min_x"] = info.min.x();
    entry["min_y"] = info.min.y();
    entry["min_z"] = info.min.z();
    entry["size_x"] = info.size.x();
    entry["size_y"] = info.size.y();
    entry["size_z"] = info.size.z();
    if (!info.symmetries_discrete.empty()) {
      nlohmann::json list = nlohmann::json::array();
      for (const Eigen::Matrix4d& m : info.symmetries_discrete) {
        nlohmann::json values = nlohmann::json::array();
        for (int i = 0; i < 16; ++i) values.push_back(m(i / 4, i % 4));
        list.push_back(values);
      }
      entry["symmetries_discrete"] = list;
    }
    if (!info.symmetries_continuous.empty()) {
      nlohmann::json list = nlohmann::json::array();
      for (const ContinuousSymmetry& c : info.symmetries_continuous) {
        list.push_back({{"axis", {c.axis.x(), c.axis.y(), c.axis.z()}},
                        {"offset", {c.offset.x(), c.offset.y(), c.offset.z()}}});
      }
      entry["symmetries_continuous"] = list;
    }
    json[std::to_string(obj_id)] = entry;
  }
  WriteJsonFile(path, json);
}

}  // namespace gigapose
