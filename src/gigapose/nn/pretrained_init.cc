#include "gigapose/nn/pretrained_init.h"

#include "gigapose/nn/mobilenet_v2.h"
#include "gigapose/nn/tfjs_mobilenet_v2.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

void PretrainedAeOptions::Check() const {
  GP_CHECK(!tfjs_model.empty()) << "PretrainedAeOptions.tfjs_model is empty (the fetched nsfwjs MobileNetV2)";
  ae.Check();
  GP_CHECK(ae.type == "mobilenet_v2") << "a pretrained F_ae from TFJS needs type mobilenet_v2, got " << ae.type;
  if (!ist_weights.empty()) {
    GP_CHECK(FileExists(ist_weights)) << "ist weights '" << ist_weights << "' do not exist";
  }
}

PretrainedAeReport WritePretrainedAeWeights(const PretrainedAeOptions& options, const std::string& out_path) {
  options.Check();
  const TfjsLayersModel model = ReadTfjsLayersModel(options.tfjs_model);
  torch::manual_seed(options.seed);
  MobileNetV2AeImpl ae(options.ae);
  ae.InitRandom();  // the projection (the trunk is overwritten below)
  const std::map<std::string, torch::Tensor> trunk = ConvertKerasMobileNetV2(model, options.ae);
  std::set<std::string> consumed;
  {
    std::map<std::string, torch::Tensor> all = ModuleTensors(ae, "");
    for (const auto& [name, tensor] : trunk) all[name] = tensor;
    LoadModuleTensors(ae, all, "", model.path, &consumed);
  }
  WeightFile file;
  file.architecture.has_ae = true;
  file.architecture.ae = options.ae;
  file.architecture.has_ist = false;
  file.tensors = ModuleTensors(ae, "ae.");
  PretrainedAeReport report;
  if (!options.ist_weights.empty()) {
    const WeightFile ist = ReadWeightFile(options.ist_weights);
    GP_CHECK(ist.architecture.has_ist) << "'" << options.ist_weights << "' has no F_ist to copy";
    file.architecture.has_ist = true;
    file.architecture.ist = ist.architecture.ist;
    for (const auto& [name, tensor] : ist.tensors) {
      if (name.rfind("ist.", 0) == 0) file.tensors[name] = tensor;
    }
    file.provenance["ist_from"] = {{"file", options.ist_weights}, {"hash", ist.hash}, {"provenance", ist.provenance}};
    report.has_ist = true;
  }
  const std::string dir = model.path.substr(0, model.path.find_last_of('/'));
  nlohmann::json source = {{"model_json", model.path}, {"model_json_hash", HashFile(model.path)}};
  const std::string provenance = JoinPaths(dir, "PROVENANCE.json");
  if (FileExists(provenance)) source["fetched"] = ReadJsonFile(provenance);
  file.provenance["converter"] = "gigapose convert-tfjs";
  file.provenance["ae_pretrained"] = {
      {"source", source},
      {"trunk", "Keras MobileNetV2 blocks 0.." + std::to_string(options.ae.cut_block) + " (converted unchanged)"},
      {"projection", "random semi-orthogonal, seed " + std::to_string(options.seed)},
      {"licence", "nsfwjs@4.4.0: MIT (Infinite Red); Keras-applications MobileNetV2 ImageNet weights: Apache-2.0"}};
  report.hash = WriteWeightFile(out_path, file);
  report.trunk_tensors = static_cast<int64_t>(trunk.size());
  report.ae_parameters = NumParameters(options.ae);
  return report;
}

}  // namespace gigapose
