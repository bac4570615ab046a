#pragma once

// Reads the reference fixtures (../shared/fixtures/reference/*.pt: torch.save of a plain dict
// str -> Tensor) into plain arrays, so that tests of torch-free layers (retrieval, estimators) can
// use them. The header is torch-free; the implementation links LibTorch (library gigapose_pt_fixture).

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace gigapose {

struct FixtureTensor {
  std::vector<int64_t> shape;
  std::string dtype;            // "float32", "float64", "int64", "uint8", "bool", ...
  std::vector<double> values;   // row-major, every dtype widened to double (exact for f32/i32/small i64)

  int64_t numel() const { return static_cast<int64_t>(values.size()); }
  double scalar() const;        // the value of a 0-d (or 1-element) tensor
  std::vector<float> AsFloat() const;
  std::vector<int64_t> AsInt64() const;
};

class PtFixture {
 public:
  // Throws gigapose::Error naming the file if it cannot be read.
  static PtFixture Load(const std::string& path);

  bool Has(const std::string& key) const { return tensors_.count(key) > 0; }
  // Throws naming the key if absent.
  const FixtureTensor& Get(const std::string& key) const;
  std::vector<std::string> Keys() const;

 private:
  std::string path_;
  std::map<std::string, FixtureTensor> tensors_;
};

}  // namespace gigapose
