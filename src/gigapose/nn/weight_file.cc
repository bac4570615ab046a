#include "gigapose/nn/weight_file.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>

#include <caffe2/serialize/inline_container.h>
#include <caffe2/serialize/read_adapter_interface.h>
#include <torch/csrc/jit/serialization/import_read.h>
#include <torch/csrc/jit/serialization/storage_context.h>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

namespace {

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::ostringstream s;
  s << "[";
  for (size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << "]";
  return s.str();
}

std::string DtypeName(const torch::Tensor& t) {
  switch (t.scalar_type()) {
    case torch::kFloat32: return "float32";
    case torch::kInt64: return "int64";
    default: return std::string(c10::toString(t.scalar_type()));
  }
}

const c10::IValue& DictGet(const c10::impl::GenericDict& dict, const std::string& key, const std::string& path) {
  auto it = dict.find(c10::IValue(key));
  GP_CHECK(it != dict.end()) << "weight file '" << path << "' has no entry '" << key << "'";
  return it->value();
}

// Reads inside the file's bytes only. LibTorch 1.13's own adapters (pickle_load's VectorReader, MemoryReadAdapter)
// copy whatever range the zip directory names, past the end of the buffer for a corrupt file.
class BoundedReadAdapter final : public caffe2::serialize::ReadAdapterInterface {
 public:
  explicit BoundedReadAdapter(const std::vector<char>& bytes) : bytes_(bytes) {}
  size_t size() const override { return bytes_.size(); }
  size_t read(uint64_t pos, void* buf, size_t n, const char* what) const override {
    if (pos >= bytes_.size()) return 0;
    n = static_cast<size_t>(std::min<uint64_t>(n, bytes_.size() - pos));
    std::memcpy(buf, bytes_.data() + pos, n);
    return n;
  }

 private:
  const std::vector<char>& bytes_;
};

// Walks the pickle's opcodes and checks what LibTorch 1.13's unpickler allocates before it reads: every
// length-prefixed argument (strings, bytes, long integers) must fit in the pickle (a 5-byte opcode could ask for
// 4 GiB) and a LONG_BINPUT memo id must be below the pickle's size (the memo table is grown to the id). An opcode
// outside the pickle protocols is an error too.
void CheckPickleLengths(const char* data, size_t size, const std::string& path) {
  size_t p = 0;
  while (p < size) {
    const size_t at = p;
    const unsigned char op = static_cast<unsigned char>(data[p++]);
    char name[8];
    std::snprintf(name, sizeof(name), "0x%02x", op);
    auto need = [&](uint64_t n) {
      GP_CHECK(n <= size - p) << "weight file '" << path << "' is corrupt: pickle opcode " << name << " at byte "
                              << at << " needs " << n << " more bytes, " << size - p << " remain";
    };
    int fixed = -1;  // bytes of a fixed-size argument
    int length = 0;  // bytes of the little-endian length of a length-prefixed argument
    int lines = 0;   // newline-terminated arguments
    switch (op) {
      // No argument.
      case '(': case ')': case ']': case '}': case 'N': case 0x88: case 0x89: case '.': case 't': case 0x85:
      case 0x86: case 0x87: case 'a': case 'e': case 's': case 'u': case 'R': case 'b': case 'Q': case 'o':
      case '0': case '1': case '2': case 'l': case 'd': case 0x81: case 0x8f: case 0x90: case 0x91: case 0x92:
      case 0x93: case 0x94: case 0x97: case 0x98:
        fixed = 0;
        break;
      case 'K': case 'q': case 'h': case 0x80: case 0x82: fixed = 1; break;
      case 'M': case 0x83: fixed = 2; break;
      case 'J': case 'r': case 'j': case 0x84: fixed = 4; break;
      case 'G': case 0x95: fixed = 8; break;
      case 'C': case 'U': case 0x8c: case 0x8a: length = 1; break;
      case 'X': case 'B': case 'T': case 0x8b: length = 4; break;
      case 0x8d: case 0x8e: case 0x96: length = 8; break;
      case 'I': case 'L': case 'F': case 'S': case 'V': case 'P': case 'p': case 'g': lines = 1; break;
      case 'c': case 'i': lines = 2; break;
      default:
        GP_THROW() << "weight file '" << path << "' is corrupt: unknown pickle opcode " << name << " at byte " << at;
    }
    if (op == '.') return;  // STOP: the unpickler reads no further
    if (fixed >= 0) {
      need(fixed);
      if (op == 'r') {  // LONG_BINPUT: the unpickler grows its memo table to the id (a writer numbers from 0)
        uint32_t id = 0;
        std::memcpy(&id, data + p, 4);
        GP_CHECK(id < size) << "weight file '" << path << "' is corrupt: pickle memo id " << id << " at byte " << at
                            << " (the pickle has " << size << " bytes)";
      }
      p += fixed;
    } else if (length > 0) {
      need(length);
      uint64_t n = 0;
      for (int i = 0; i < length; ++i) n |= static_cast<uint64_t>(static_cast<unsigned char>(data[p + i])) << (8 * i);
      p += length;
      need(n);
      p += n;
    } else {
      for (int i = 0; i < lines; ++i) {
        const void* nl = std::memchr(data + p, '\n', size - p);
        GP_CHECK(nl != nullptr) << "weight file '" << path << "' is corrupt: pickle opcode " << name << " at byte "
                                << at << " has no end of line";
        p = static_cast<const char*>(nl) - data + 1;
      }
    }
  }
  GP_THROW() << "weight file '" << path << "' is corrupt: its pickle has no STOP opcode";
}

// A little-endian unsigned integer of n bytes at offset `at` of the file, which must hold them.
uint64_t ReadLe(const std::vector<char>& bytes, uint64_t at, int n, const std::string& path) {
  GP_CHECK(at <= bytes.size() && static_cast<uint64_t>(n) <= bytes.size() - at)
      << "weight file '" << path << "' is corrupt: its zip directory points to byte " << at << " of "
      << bytes.size();
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= static_cast<uint64_t>(static_cast<unsigned char>(bytes[at + i])) << (8 * i);
  return v;
}

// Every record's uncompressed size, as the zip's central directory states it, must fit in the file: LibTorch's
// getRecord allocates that size before reading. miniz compares a stored record's size with the file, but not when
// the 32-bit field holds the zip64 marker 0xFFFFFFFF (the size is then the zip64 extra field's, or the marker
// itself when there is none), nor a compressed record's. PyTorchStreamWriter and torch.save store records
// uncompressed, so no record of a real weight file is larger than the file. The layout is PKWARE's APPNOTE
// (4.3.12 central directory header, 4.3.14-4.3.16 zip64 and end of central directory records, 4.5.3 zip64 extra
// field); the archive already opened with miniz, which found the same directory.
void CheckZipRecordSizes(const std::vector<char>& bytes, const std::string& path) {
  const uint64_t size = bytes.size();
  auto signature_at = [&](uint64_t at, uint32_t sig) { return at + 4 <= size && ReadLe(bytes, at, 4, path) == sig; };
  uint64_t end = size >= 22 ? size - 22 : 0;  // the end of central directory record, after at most a 64 KiB comment
  while (end > 0 && size - end < 22 + 65536 && !signature_at(end, 0x06054b50)) --end;
  GP_CHECK(signature_at(end, 0x06054b50)) << "weight file '" << path << "' is corrupt: no zip directory";
  uint64_t entries = ReadLe(bytes, end + 10, 2, path), offset = ReadLe(bytes, end + 16, 4, path);
  if (end >= 20 && signature_at(end - 20, 0x07064b50)) {  // the zip64 end record (PyTorchStreamWriter writes one)
    const uint64_t record = ReadLe(bytes, end - 20 + 8, 8, path);
    GP_CHECK(signature_at(record, 0x06064b50)) << "weight file '" << path << "' is corrupt: no zip64 directory";
    entries = ReadLe(bytes, record + 32, 8, path);
    offset = ReadLe(bytes, record + 48, 8, path);
  }
  for (uint64_t i = 0, at = offset; i < entries; ++i) {
    GP_CHECK(signature_at(at, 0x02014b50)) << "weight file '" << path << "' is corrupt: zip directory entry " << i
                                           << " at byte " << at << " has no signature";
    uint64_t record_size = ReadLe(bytes, at + 24, 4, path);
    const uint64_t name_size = ReadLe(bytes, at + 28, 2, path), extra_size = ReadLe(bytes, at + 30, 2, path);
    const uint64_t comment_size = ReadLe(bytes, at + 32, 2, path);
    const uint64_t name_at = at + 46, extra_end = name_at + name_size + extra_size;
    GP_CHECK(extra_end + comment_size <= size) << "weight file '" << path << "' is corrupt: zip directory entry "
                                               << i << " at byte " << at << " ends past the file";
    for (uint64_t e = name_at + name_size; record_size == 0xFFFFFFFF && e + 4 <= extra_end;) {
      const uint64_t id = ReadLe(bytes, e, 2, path), n = ReadLe(bytes, e + 2, 2, path);
      if (id == 0x0001 && n >= 8) record_size = ReadLe(bytes, e + 4, 8, path);  // zip64: the size comes first
      if (id == 0x0001) break;
      e += 4 + n;
    }
    const std::string name(bytes.data() + name_at, static_cast<size_t>(name_size));
    GP_CHECK(record_size <= size) << "weight file '" << path << "' is corrupt: zip record '" << name << "' states "
                                  << record_size << " bytes, more than the file's " << size;
    at = extra_end + comment_size;
  }
}

// torch::pickle_load, with the file's bounds respected: the zip is read through BoundedReadAdapter, no record may
// state more bytes than the file has (CheckZipRecordSizes), the pickle is checked by CheckPickleLengths, and every
// tensor record data/<key> is loaded first as a storage of the record's true size (the unpickler otherwise sizes
// a storage by the element count the pickle states, whatever the record holds), so that CheckTensorBytes can
// compare each tensor with the bytes it has.
c10::IValue LoadPickle(const std::vector<char>& bytes, const std::string& path) {
  caffe2::serialize::PyTorchStreamReader reader(std::make_shared<BoundedReadAdapter>(bytes));
  CheckZipRecordSizes(bytes, path);
  GP_CHECK(reader.hasRecord("data.pkl")) << "weight file '" << path << "' has no data.pkl (not a torch pickle)";
  {
    auto [pickle, pickle_size] = reader.getRecord("data.pkl");
    CheckPickleLengths(static_cast<const char*>(pickle.get()), pickle_size, path);
  }
  auto storages = std::make_shared<torch::jit::DeserializationStorageContext>();
  for (const std::string& name : reader.getAllRecords()) {
    if (name.rfind("data/", 0) != 0) continue;
    GP_CHECK(!storages->hasStorage(name.substr(5))) << "weight file '" << path << "' has two records '" << name << "'";
    auto [data, nbytes] = reader.getRecord(name);
    storages->addStorage(name.substr(5), c10::Storage(c10::Storage::use_byte_size_t(), nbytes, std::move(data),
                                                      /*allocator=*/nullptr, /*resizable=*/false));
  }
  return torch::jit::readArchiveAndTensors("data", /*pickle_prefix=*/"", /*tensor_prefix=*/"", c10::nullopt,
                                           c10::nullopt, c10::nullopt, reader,
                                           torch::jit::Unpickler::defaultTypeParser, storages);
}

// A tensor's elements must lie inside its storage (offset and strides come from the pickle).
void CheckTensorBytes(const torch::Tensor& t, const std::string& name, const std::string& path) {
  GP_CHECK(t.defined() && t.layout() == torch::kStrided && t.device().is_cpu())
      << "weight file '" << path << "': tensor '" << name << "' is not a dense CPU tensor";
  if (t.numel() == 0) return;
  GP_CHECK(t.storage_offset() >= 0) << "weight file '" << path << "': tensor '" << name << "' has storage offset "
                                    << t.storage_offset();
  __int128 last = t.storage_offset();
  for (int64_t d = 0; d < t.dim(); ++d) {
    GP_CHECK(t.stride(d) >= 0) << "weight file '" << path << "': tensor '" << name << "' has stride " << t.stride(d);
    last += static_cast<__int128>(t.size(d) - 1) * t.stride(d);
  }
  const __int128 needed = (last + 1) * static_cast<__int128>(t.element_size());
  GP_CHECK(needed <= static_cast<__int128>(t.storage().nbytes()))
      << "weight file '" << path << "' is corrupt: tensor '" << name << "' (shape " << ShapeString(t.sizes().vec())
      << ", offset " << t.storage_offset() << ") reaches byte " << static_cast<long double>(needed)
      << " of a data record of " << t.storage().nbytes() << " bytes";
}

WeightFile ReadWeightFileBytes(const std::vector<char>& bytes, const std::string& path);

}  // namespace

void CheckTensorsMatchArchitecture(const std::map<std::string, torch::Tensor>& tensors,
                                   const NetworkArchitecture& architecture, const std::string& source) {
  std::set<std::string> expected_names;
  for (const TensorSpec& spec : ExpectedTensors(architecture)) {
    expected_names.insert(spec.name);
    auto it = tensors.find(spec.name);
    GP_CHECK(it != tensors.end()) << "weight file '" << source << "' is missing tensor '" << spec.name << "' (shape "
                                  << ShapeString(spec.shape) << ")";
    GP_CHECK(it->second.defined()) << "weight file '" << source << "': tensor '" << spec.name << "' is undefined";
    GP_CHECK(it->second.sizes().vec() == spec.shape)
        << "weight file '" << source << "': tensor '" << spec.name << "' has shape "
        << ShapeString(it->second.sizes().vec()) << ", the architecture needs " << ShapeString(spec.shape);
    GP_CHECK(DtypeName(it->second) == spec.dtype) << "weight file '" << source << "': tensor '" << spec.name
                                                  << "' has dtype " << DtypeName(it->second) << ", expected "
                                                  << spec.dtype;
  }
  for (const auto& item : tensors) {
    GP_CHECK(expected_names.count(item.first)) << "weight file '" << source << "' has an unexpected tensor '"
                                               << item.first << "' (shape " << ShapeString(item.second.sizes().vec())
                                               << ") that the architecture does not use";
  }
}

WeightFile ReadWeightFile(const std::string& path) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  try {
    return ReadWeightFileBytes(bytes, path);
  } catch (const c10::Error& e) {  // a LibTorch check after the pickle was read (tensor conversion, ...)
    std::string what = e.what_without_backtrace();
    if (what.size() > 300) what = what.substr(0, 300) + "...";
    GP_THROW() << "weight file '" << path << "' is corrupt: " << what;
  }
}

namespace {

WeightFile ReadWeightFileBytes(const std::vector<char>& bytes, const std::string& path) {
  c10::IValue root;
  try {
    root = LoadPickle(bytes, path);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    // c10::Error::what() carries a C++ stack trace; the message alone says what LibTorch found.
    const auto* torch_error = dynamic_cast<const c10::Error*>(&e);
    std::string what = torch_error ? torch_error->what_without_backtrace() : e.what();
    if (what.size() > 300) what = what.substr(0, 300) + "...";
    GP_THROW() << "weight file '" << path << "' is not a readable torch pickle (truncated or corrupt?): " << what;
  }
  GP_CHECK(root.isGenericDict()) << "weight file '" << path << "' is not a plain dict (got " << root.tagKind() << ")";
  const c10::impl::GenericDict dict = root.toGenericDict();
  const c10::IValue& format = DictGet(dict, "format", path);
  GP_CHECK(format.isString() && format.toStringRef() == kWeightFileFormat)
      << "weight file '" << path << "' has format " << (format.isString() ? format.toStringRef() : format.tagKind())
      << ", expected '" << kWeightFileFormat << "'";
  const c10::IValue& version = DictGet(dict, "version", path);
  GP_CHECK(version.isInt()) << "weight file '" << path << "': 'version' is not an integer";
  GP_CHECK(version.toInt() == kWeightFileVersion) << "weight file '" << path << "' has unknown version "
                                                  << version.toInt() << " (this build reads version "
                                                  << kWeightFileVersion << ")";
  const c10::IValue& meta_value = DictGet(dict, "meta", path);
  GP_CHECK(meta_value.isString()) << "weight file '" << path << "': 'meta' is not a JSON string";
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(meta_value.toStringRef());
  } catch (const std::exception& e) {
    GP_THROW() << "weight file '" << path << "': 'meta' is not valid JSON: " << e.what();
  }
  GP_CHECK(meta.is_object() && meta.contains("architecture"))
      << "weight file '" << path << "': 'meta' has no 'architecture'";
  WeightFile weights;
  try {
    weights.architecture = NetworkArchitectureFromJson(meta.at("architecture"));
  } catch (const Error& e) {
    GP_THROW() << "weight file '" << path << "': " << e.what();
  }
  if (meta.contains("provenance")) weights.provenance = meta.at("provenance");
  const c10::IValue& tensors_value = DictGet(dict, "tensors", path);
  GP_CHECK(tensors_value.isGenericDict()) << "weight file '" << path << "': 'tensors' is not a plain dict";
  for (const auto& item : tensors_value.toGenericDict()) {
    GP_CHECK(item.key().isString()) << "weight file '" << path << "': a tensor name is not a string";
    const std::string name = item.key().toStringRef();
    GP_CHECK(item.value().isTensor()) << "weight file '" << path << "': entry '" << name << "' is not a tensor";
    CheckTensorBytes(item.value().toTensor(), name, path);
    weights.tensors[name] = item.value().toTensor().contiguous();
  }
  CheckTensorsMatchArchitecture(weights.tensors, weights.architecture, path);
  weights.hash = HashBytes(bytes.data(), bytes.size());
  return weights;
}

}  // namespace

std::string WriteWeightFile(const std::string& path, const WeightFile& weights) {
  weights.architecture.Check();
  CheckTensorsMatchArchitecture(weights.tensors, weights.architecture, path);
  nlohmann::json meta = {{"architecture", ToJson(weights.architecture)}, {"provenance", weights.provenance}};
  c10::Dict<std::string, at::Tensor> tensors;
  for (const auto& item : weights.tensors) tensors.insert(item.first, item.second.detach().cpu().contiguous());
  c10::impl::GenericDict root(c10::StringType::get(), c10::AnyType::get());
  root.insert(std::string("format"), std::string(kWeightFileFormat));
  root.insert(std::string("version"), static_cast<int64_t>(kWeightFileVersion));
  root.insert(std::string("meta"), meta.dump());
  root.insert(std::string("tensors"), c10::IValue(tensors));
  const std::vector<char> bytes = torch::pickle_save(c10::IValue(root));
  WriteBinaryFile(path, bytes.data(), bytes.size());
  return HashBytes(bytes.data(), bytes.size());
}

void LoadModuleTensors(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& tensors,
                       const std::string& prefix, const std::string& source, std::set<std::string>* consumed) {
  torch::NoGradGuard no_grad;
  auto copy = [&](const std::string& name, torch::Tensor& target) {
    const std::string key = prefix + name;
    auto it = tensors.find(key);
    GP_CHECK(it != tensors.end()) << "weight file '" << source << "' is missing tensor '" << key << "'";
    GP_CHECK(it->second.sizes() == target.sizes())
        << "weight file '" << source << "': tensor '" << key << "' has shape " << ShapeString(it->second.sizes().vec())
        << ", the network needs " << ShapeString(target.sizes().vec());
    target.copy_(it->second);
    if (consumed) consumed->insert(key);
  };
  for (auto& item : module.named_parameters(true)) copy(item.key(), item.value());
  for (auto& item : module.named_buffers(true)) copy(item.key(), item.value());
}

std::map<std::string, torch::Tensor> ModuleTensors(torch::nn::Module& module, const std::string& prefix) {
  std::map<std::string, torch::Tensor> out;
  for (const auto& item : module.named_parameters(true)) {
    out[prefix + item.key()] = item.value().detach().to(torch::kCPU, torch::kFloat32).contiguous().clone();
  }
  for (const auto& item : module.named_buffers(true)) {
    const torch::Tensor t = item.value().detach().cpu();
    // Module::to(dtype) also converts integer buffers (BatchNorm num_batches_tracked), so restore int64.
    const bool counter = item.key().size() >= 19 && item.key().substr(item.key().size() - 19) == "num_batches_tracked";
    out[prefix + item.key()] = t.to(counter ? torch::kInt64 : torch::kFloat32).contiguous().clone();
  }
  return out;
}

}  // namespace gigapose
