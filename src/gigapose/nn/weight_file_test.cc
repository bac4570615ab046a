#include "gigapose/nn/weight_file.h"

#include <algorithm>

#include <gtest/gtest.h>

#include "gigapose/nn/ae_net.h"
#include "gigapose/nn/ist_net.h"
#include "gigapose/nn/torch_test_util.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

NetworkArchitecture SmallArchitecture() {
  NetworkArchitecture a;
  a.ae = AeNetArchitecture::Preset("vit_tiny");
  a.ae.depth = 1;
  a.ist.initial_dim = 8;
  a.ist.block_dims = {8, 8, 16, 16};
  a.ist.descriptor_size = 8;
  a.ist.hidden_dim = 8;
  return a;
}

WeightFile RandomWeights(const NetworkArchitecture& a) {
  WeightFile w;
  w.architecture = a;
  w.provenance = {{"source", "unit test"}};
  torch::manual_seed(3);
  DinoVisionTransformer ae(a.ae);
  ae->InitRandom();
  IstNet ist(a.ist);
  ist->InitRandom();
  w.tensors = ModuleTensors(*ae, "ae.");
  for (auto& item : ModuleTensors(*ist, "ist.")) w.tensors.insert(item);
  return w;
}

// Writes a torch pickle of an arbitrary root dict.
void WriteRaw(const std::string& path, const c10::impl::GenericDict& root) {
  const std::vector<char> bytes = torch::pickle_save(c10::IValue(root));
  WriteBinaryFile(path, bytes.data(), bytes.size());
}

c10::impl::GenericDict Root(const std::string& format, int64_t version, const std::string& meta,
                            const std::map<std::string, torch::Tensor>& tensors) {
  c10::Dict<std::string, at::Tensor> t;
  for (const auto& item : tensors) t.insert(item.first, item.second);
  c10::impl::GenericDict root(c10::StringType::get(), c10::AnyType::get());
  root.insert(std::string("format"), format);
  root.insert(std::string("version"), version);
  root.insert(std::string("meta"), meta);
  root.insert(std::string("tensors"), c10::IValue(t));
  return root;
}

std::string MetaJson(const NetworkArchitecture& a) {
  return nlohmann::json{{"architecture", ToJson(a)}, {"provenance", nlohmann::json::object()}}.dump();
}

// The error message of reading `path` (fails the test if it does not throw).
std::string ReadError(const std::string& path) {
  try {
    ReadWeightFile(path);
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "reading '" << path << "' did not throw";
  return "";
}

TEST(WeightFile, RoundTripKeepsEveryTensorAndTheArchitecture) {
  const std::string dir = gigapose::testing::CreateTestDir();
  const NetworkArchitecture a = SmallArchitecture();
  const WeightFile w = RandomWeights(a);
  const std::string path = dir + "/w.gpw";
  const std::string hash = WriteWeightFile(path, w);
  const WeightFile r = ReadWeightFile(path);
  EXPECT_EQ(r.hash, hash);
  EXPECT_EQ(r.hash, HashFile(path));
  EXPECT_EQ(ToJson(r.architecture), ToJson(a));
  EXPECT_EQ(r.provenance.at("source"), "unit test");
  ASSERT_EQ(r.tensors.size(), w.tensors.size());
  ASSERT_EQ(r.tensors.size(), ExpectedTensors(a).size());
  for (const auto& item : w.tensors) {
    ASSERT_TRUE(r.tensors.count(item.first)) << item.first;
    EXPECT_TRUE(torch::equal(r.tensors.at(item.first), item.second)) << item.first;
  }
  EXPECT_EQ(r.tensors.at("ist.backbone.bn1.num_batches_tracked").scalar_type(), torch::kInt64);
}

TEST(WeightFile, RejectsMissingExtraMisshapedAndMistypedTensors) {
  const std::string dir = gigapose::testing::CreateTestDir();
  const NetworkArchitecture a = SmallArchitecture();
  const WeightFile good = RandomWeights(a);
  {
    auto t = good.tensors;
    t.erase("ae.blocks.0.attn.qkv.weight");
    WriteRaw(dir + "/missing.gpw", Root(kWeightFileFormat, 1, MetaJson(a), t));
    const std::string e = ReadError(dir + "/missing.gpw");
    EXPECT_NE(e.find("missing.gpw"), std::string::npos) << e;
    EXPECT_NE(e.find("missing tensor 'ae.blocks.0.attn.qkv.weight'"), std::string::npos) << e;
  }
  {
    auto t = good.tensors;
    t["ae.blocks.1.norm1.weight"] = torch::ones({96});
    WriteRaw(dir + "/extra.gpw", Root(kWeightFileFormat, 1, MetaJson(a), t));
    const std::string e = ReadError(dir + "/extra.gpw");
    EXPECT_NE(e.find("unexpected tensor 'ae.blocks.1.norm1.weight'"), std::string::npos) << e;
  }
  {
    auto t = good.tensors;
    t["ist.regressor.scale_predictor.4.weight"] = torch::ones({2, 8});
    WriteRaw(dir + "/shape.gpw", Root(kWeightFileFormat, 1, MetaJson(a), t));
    const std::string e = ReadError(dir + "/shape.gpw");
    EXPECT_NE(e.find("'ist.regressor.scale_predictor.4.weight' has shape [2, 8]"), std::string::npos) << e;
  }
  {
    auto t = good.tensors;
    t["ae.norm.bias"] = torch::zeros({96}, torch::kFloat64);
    WriteRaw(dir + "/dtype.gpw", Root(kWeightFileFormat, 1, MetaJson(a), t));
    const std::string e = ReadError(dir + "/dtype.gpw");
    EXPECT_NE(e.find("'ae.norm.bias' has dtype"), std::string::npos) << e;
  }
  // The writer refuses the same mistakes.
  WeightFile bad = good;
  bad.tensors.erase("ae.cls_token");
  EXPECT_THROW(WriteWeightFile(dir + "/never.gpw", bad), Error);
  EXPECT_FALSE(FileExists(dir + "/never.gpw"));
}

TEST(WeightFile, RejectsWrongFormatVersionMetaAndCorruptFiles) {
  const std::string dir = gigapose::testing::CreateTestDir();
  const NetworkArchitecture a = SmallArchitecture();
  const WeightFile good = RandomWeights(a);
  WriteRaw(dir + "/format.gpw", Root("something-else", 1, MetaJson(a), good.tensors));
  EXPECT_NE(ReadError(dir + "/format.gpw").find("format"), std::string::npos);
  WriteRaw(dir + "/version.gpw", Root(kWeightFileFormat, 2, MetaJson(a), good.tensors));
  EXPECT_NE(ReadError(dir + "/version.gpw").find("unknown version 2"), std::string::npos);
  WriteRaw(dir + "/meta.gpw", Root(kWeightFileFormat, 1, "{not json", good.tensors));
  EXPECT_NE(ReadError(dir + "/meta.gpw").find("not valid JSON"), std::string::npos);
  nlohmann::json arch = ToJson(a);
  arch["ae"].erase("depth");
  WriteRaw(dir + "/arch.gpw", Root(kWeightFileFormat, 1, nlohmann::json{{"architecture", arch}}.dump(), good.tensors));
  EXPECT_NE(ReadError(dir + "/arch.gpw").find("'depth'"), std::string::npos);

  const std::string path = dir + "/good.gpw";
  WriteWeightFile(path, good);
  const std::vector<char> bytes = ReadBinaryFile(path);
  WriteBinaryFile(dir + "/truncated.gpw", bytes.data(), bytes.size() / 2);
  EXPECT_NE(ReadError(dir + "/truncated.gpw").find("truncated.gpw"), std::string::npos);
  const std::string garbage = "this is not a torch file at all";
  WriteBinaryFile(dir + "/garbage.gpw", garbage.data(), garbage.size());
  EXPECT_NE(ReadError(dir + "/garbage.gpw").find("garbage.gpw"), std::string::npos);
  EXPECT_NE(ReadError(dir + "/absent.gpw").find("absent.gpw"), std::string::npos);
  // A plain tensor dict (e.g. a fixture) is not a weight file.
  EXPECT_NE(ReadError(gigapose::testing::TestDataPath("reference/crop_subset.pt")).find("'format'"),
            std::string::npos);
}

TEST(WeightFile, LoadModuleTensorsChecksShapes) {
  const NetworkArchitecture a = SmallArchitecture();
  const WeightFile w = RandomWeights(a);
  IstNet ist(a.ist);
  std::set<std::string> consumed;
  LoadModuleTensors(*ist, w.tensors, "ist.", "w.gpw", &consumed);
  EXPECT_EQ(consumed.size(), ExpectedTensors(a.ist).size());
  IstNetArchitecture wider = a.ist;
  wider.hidden_dim = 16;
  IstNet other(wider);
  EXPECT_THROW(LoadModuleTensors(*other, w.tensors, "ist.", "w.gpw", nullptr), Error);
}

// Fuzzing regressions (docs/FUZZING.md; the pickles are also in fuzz/corpus/weight_pickle/).
// A torch zip holding `pickle` as data.pkl and `records` as data/<key>, laid out as torch::pickle_save does.
std::string WriteZip(const std::string& path, const std::string& pickle,
                     const std::map<std::string, std::string>& records = {}) {
  const std::vector<char> zip = gigapose::testing::TorchZip(pickle, records);
  WriteBinaryFile(path, zip.data(), zip.size());
  return path;
}

TEST(WeightFile, FuzzLengthsAndMemoIdsPastThePickleAreErrorsNotHugeAllocations) {
  const std::string dir = gigapose::testing::CreateTestDir();
  // BINUNICODE announcing 2 GiB: LibTorch's unpickler allocated the string before reading it.
  const std::string string_path = WriteZip(dir + "/string.gpw", std::string("\x80\x02X\xff\xff\xff\x7f" "abc", 10));
  EXPECT_NE(ReadError(string_path).find("needs 2147483647 more bytes"), std::string::npos) << ReadError(string_path);
  // LONG_BINPUT with memo id 2^31: the memo table was grown to 2^31 entries (32 GiB).
  const std::string memo_path = WriteZip(dir + "/memo.gpw", std::string("\x80\x02N" "r\x00\x00\x00\x80" ".", 9));
  EXPECT_NE(ReadError(memo_path).find("memo id 2147483648"), std::string::npos) << ReadError(memo_path);
  EXPECT_NE(ReadError(WriteZip(dir + "/opcode.gpw", "\x80\x02\xff.")).find("unknown pickle opcode 0xff"),
            std::string::npos);
  EXPECT_NE(ReadError(WriteZip(dir + "/stop.gpw", "\x80\x02N")).find("no STOP"), std::string::npos);
}

TEST(WeightFile, FuzzTensorPastItsDataRecordIsAnError) {
  // LibTorch sizes a storage by the element count the pickle states, not by its record: a tensor whose record is
  // shorter than its shape (or whose storage offset is past it) was read past the end of the record's buffer.
  const std::string dir = gigapose::testing::CreateTestDir();
  const std::string good = dir + "/good.gpw";
  WriteWeightFile(good, RandomWeights(SmallArchitecture()));
  std::map<std::string, std::string> records = gigapose::testing::ZipRecords(good), tensors;
  for (const auto& [name, bytes] : records) {
    if (name.rfind("data/", 0) == 0) tensors[name.substr(5)] = bytes.substr(0, bytes.size() / 2);
  }
  const std::string path = WriteZip(dir + "/short.gpw", records.at("data.pkl"), tensors);
  EXPECT_NE(ReadError(path).find("of a data record of"), std::string::npos) << ReadError(path);
  // The same records in full read back (the zip writer above is faithful).
  for (auto& [key, bytes] : tensors) bytes = records.at("data/" + key);
  EXPECT_EQ(ReadWeightFile(WriteZip(dir + "/full.gpw", records.at("data.pkl"), tensors)).tensors.size(),
            RandomWeights(SmallArchitecture()).tensors.size());
}

TEST(WeightFile, FuzzRecordSizeMarkerIsAnErrorNotA4GiBAllocation) {
  // The tiny ISTNet weight file (fuzz/corpus/weight_file/tiny_ist.gpw) with the mutation the weight_file fuzzer
  // found: the central directory states 0xFFFFFFFF (the zip64 marker, without a zip64 extra field) as the size of
  // archive/data/2, so miniz skipped its size check and getRecord allocated 4 GiB before reading.
  const std::string path = gigapose::testing::TestDataPath("fuzz/weight_file_record_size_marker.gpw");
  const std::string message = ReadError(path);
  EXPECT_NE(message.find("weight file '" + path + "' is corrupt: zip record 'archive/data/2' states 4294967295 bytes"),
            std::string::npos)
      << message;
  // The same file with the true size (4) reads.
  std::vector<char> bytes = ReadBinaryFile(path);
  const std::string marker("\xff\xff\xff\xff", 4);
  const auto at = std::search(bytes.begin(), bytes.end(), marker.begin(), marker.end());
  ASSERT_NE(at, bytes.end());
  std::copy_n("\x04\x00\x00\x00", 4, at);
  const std::string fixed = gigapose::testing::CreateTestDir() + "/fixed.gpw";
  WriteBinaryFile(fixed, bytes.data(), bytes.size());
  EXPECT_FALSE(ReadWeightFile(fixed).tensors.empty());
}

TEST(WeightFile, FuzzCorruptZipIsAnErrorWithoutLibTorchsStackTrace) {
  // A mutated tiny weight file whose zip directory made pickle_load's reader copy past the end of the file
  // (heap-buffer-overflow); LibTorch's errors also carried a C++ stack trace ("Exception raised from ... frame #0").
  const std::string overread = gigapose::testing::TestDataPath("fuzz/weight_file_zip_overread.gpw");
  const std::string dir = gigapose::testing::CreateTestDir();
  const std::string text = dir + "/text.gpw";
  WriteTextFile(text, "{\"this\": \"is JSON, not a weight file\"}\n");
  for (const std::string& path : {overread, text}) {
    const std::string message = ReadError(path);
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_EQ(message.find("frame #"), std::string::npos) << message;
    EXPECT_EQ(message.find("Exception raised from"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace gigapose
