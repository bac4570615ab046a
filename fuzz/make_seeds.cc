// Writes the binary seeds of fuzz/corpus/ (docs/FUZZING.md): the tiny template bank (float32 and float16
// features) and its JSON header, the tiny weight files (tiny_weights.h) and their data.pkl. The text seeds
// (PLY, CSV, JSON) are small files kept as they are.
//
//   build-fuzz/make_seeds fuzz/corpus

#include <cstdio>
#include <string>

#include "gigapose/util/file.h"
#include "tiny_inputs.h"
#include "tiny_weights.h"

using namespace gigapose;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds CORPUS_DIR\n");
    return 2;
  }
  const std::string corpus = argv[1];
  for (const char* dir : {"template_bank", "template_bank_header", "weight_file", "weight_pickle"}) {
    CreateDirs(corpus + "/" + dir);
  }
  const TemplateBank bank = fuzz::TinyBank();
  for (bool half : {false, true}) {
    const std::string name = half ? "tiny_f16" : "tiny_f32";
    const std::string path = corpus + "/template_bank/" + name + ".bank";
    bank.Save(path, half);
    std::string header;
    std::vector<char> blobs;
    fuzz::SplitBankFile(ReadBinaryFile(path), &header, &blobs);
    WriteTextFile(corpus + "/template_bank_header/" + name + ".json", header);
  }
  for (const char* kind : {"vit", "ist"}) {
    const std::string path = corpus + "/weight_file/tiny_" + std::string(kind) + ".gpw";
    WriteWeightFile(path, fuzz::TinyWeights(kind));
    ReadWeightFile(path);
    WriteTextFile(corpus + "/weight_pickle/tiny_" + std::string(kind) + ".pkl",
                  gigapose::testing::ZipRecords(path).at("data.pkl"));
  }
  std::printf("seeds written under %s\n", corpus.c_str());
  return 0;
}
