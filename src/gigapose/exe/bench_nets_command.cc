// gigapose bench-nets: speed of F_ae (DINOv2 ViT) and F_ist (ISTNet backbone) on random-init weights, beside the
// machine's measured matrix-multiply peak for each dtype, so that every network row reads as a fraction of peak.
//
// Each (network, batch, dtype) configuration runs in its own child process (this binary, hidden option
// --single) so that its peak RSS is its own; the parent prints one table.

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include <CLI/CLI.hpp>

#include "gigapose/nn/gemm_peak.h"
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/util/check.h"
#include "gigapose/util/timer.h"

namespace gigapose {

namespace {

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream stream(s);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

double PeakRssMb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0.0;
}

// The peak row's matrix product: ViT-L's MLP expansion (1024 -> 4096) on 2048 tokens (8 images of 257 tokens).
constexpr int64_t kGemmM = 2048, kGemmK = 1024, kGemmN = 4096;
// Two implementations: torch::mm (fp32: OpenBLAS; bf16: oneDNN's matmul, as the networks' linear layers) and
// oneDNN's own dnnl_sgemm (fp32 only in the C API; the retrieval's matmul). The peak of a dtype is the faster.
constexpr const char* kGemmTorch = "gemm_torch";
constexpr const char* kGemmDnnl = "gemm_dnnl";

// The "dtype" of float32 networks whose linear layers go through LibTorch's BLAS (--torch-linear) instead of
// oneDNN's sgemm (the default).
constexpr const char* kFp32Blas = "fp32-blas";

bool IsGemm(const std::string& net) { return net == kGemmTorch || net == kGemmDnnl; }

std::string NetLabel(const std::string& net) {
  if (net == "ist") return "F_ist ResNet";
  const std::string shape = std::to_string(kGemmM) + "x" + std::to_string(kGemmK) + "x" + std::to_string(kGemmN);
  if (net == kGemmTorch) return "GEMM torch::mm " + shape;
  if (net == kGemmDnnl) return "GEMM dnnl_sgemm " + shape;
  return "F_ae " + net;
}

// Median ms of `iters` timed calls of `pass` after one warm-up.
template <typename Pass>
double MedianMs(int iters, Pass&& pass) {
  pass();
  std::vector<double> ms;
  for (int i = 0; i < iters; ++i) {
    Timer timer;
    pass();
    ms.push_back(timer.ElapsedMs());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

// A GEMM peak row: `net` (kGemmTorch or kGemmDnnl) on the shape above in `dtype`. A peak is the best a machine
// does, so the row is the fastest of 4 x `iters` timed passes of `batch` products each (after a warm-up pass; the
// VMs here share their host, and a median of a few passes moved by 1.7x between runs). Prints the RESULT line.
int RunGemm(const std::string& net, int batch, const std::string& dtype, int iters, int threads) {
  const GemmBackend backend = net == kGemmTorch ? GemmBackend::kTorchMm : GemmBackend::kDnnlSgemm;
  const double ms = BestGemmMs(backend, dtype == "bf16", kGemmM, kGemmK, kGemmN, batch, 4 * iters, threads);
  std::printf("RESULT %.3f %.1f %.4f\n", ms, PeakRssMb(), 2.0 * kGemmM * kGemmK * kGemmN / 1e9);
  return 0;
}

// Runs one configuration in this process; prints "RESULT <ms/image> <peak MB> <GFLOP/image>".
int RunSingle(const std::string& net, int batch, const std::string& dtype, int iters, int threads) {
  GP_CHECK(dtype == "fp32" || dtype == "bf16" || dtype == kFp32Blas)
      << "unknown dtype '" << dtype << "' (fp32, bf16, " << kFp32Blas << ")";
  if (IsGemm(net)) return RunGemm(net, batch, dtype, iters, threads);
  NetworkArchitecture arch;
  double flops = 0;
  if (net == "ist") {
    arch.has_ae = false;
    flops = ForwardFlops(arch.ist);
  } else {
    arch.has_ist = false;
    arch.ae = AeNetArchitecture::Preset(net);
    flops = ForwardFlops(arch.ae);
  }
  NetworkOptions options;
  options.bf16 = dtype == "bf16";
  options.batch_size = batch;
  options.num_threads = threads;
  options.dnnl_linear = dtype != kFp32Blas;
  const auto nets = GigaPoseNetworks::CreateRandom(arch, options, 0);
  std::mt19937 rng(1);
  std::normal_distribution<float> normal;
  std::vector<float> images(static_cast<size_t>(batch) * 3 * kCropSize * kCropSize);
  for (float& v : images) v = normal(rng);
  auto pass = [&]() {
    if (net == "ist") return nets->IstFeatures(images.data(), batch).n;
    return nets->AeFeatures(images.data(), batch).n;
  };
  const double median = MedianMs(iters, pass);
  std::printf("RESULT %.3f %.1f %.4f\n", median / batch, PeakRssMb(), flops / 1e9);
  return 0;
}

struct Row {
  std::string net, dtype;
  int batch = 0;
  bool ok = false;
  double ms = 0, rss = 0, gflop = 0;
};

// Runs every (network, batch, dtype) configuration in a child process of this binary (bench-nets --single) and
// collects its RESULT line; a configuration whose child fails is a row with ok = false.
std::vector<Row> RunConfigurations(const std::vector<std::string>& nets, const std::vector<int>& batch_list,
                                   const std::vector<std::string>& dtype_list, int iters, int threads) {
  // popen runs a shell, so /proc/self/exe must be resolved here (in the shell it would name the shell).
  char self[4096] = {0};
  const ssize_t self_len = readlink("/proc/self/exe", self, sizeof(self) - 1);
  GP_CHECK(self_len > 0) << "cannot resolve /proc/self/exe to start the benchmark child processes";
  const std::string exe(self, static_cast<size_t>(self_len));

  std::vector<Row> rows;
  for (const std::string& net : nets) {
    for (int batch : batch_list) {
      for (const std::string& dtype : dtype_list) {
        Row row{net, dtype, batch};
        const std::string command = "'" + exe + "' bench-nets --single " + net + ":" + std::to_string(batch) + ":" +
                                    dtype + " --iters " + std::to_string(iters) + " --threads " +
                                    std::to_string(threads) + " 2>/dev/null";
        std::fprintf(stderr, "bench-nets: %s batch %d %s ...\n", NetLabel(net).c_str(), batch, dtype.c_str());
        if (FILE* pipe = popen(command.c_str(), "r")) {
          char line[512];
          while (std::fgets(line, sizeof(line), pipe)) {
            if (std::sscanf(line, "RESULT %lf %lf %lf", &row.ms, &row.rss, &row.gflop) == 3) row.ok = true;
          }
          row.ok = pclose(pipe) == 0 && row.ok;
        }
        rows.push_back(row);
      }
    }
  }

  return rows;
}

// The Markdown table of `rows` (each network row also as a percentage of the GEMM peak row of its dtype), then the
// GigaPose-scale numbers against the speed issue's targets (2 cores).
void PrintRows(const std::vector<Row>& rows, const std::vector<int>& batch_list,
               const std::vector<std::string>& dtype_list) {
  auto find = [&](const std::string& net, int batch, const std::string& dtype) -> const Row* {
    for (const Row& r : rows) {
      if (r.ok && r.net == net && r.batch == batch && r.dtype == dtype) return &r;
    }
    return nullptr;
  };
  auto gflops = [](const Row& r) { return r.gflop / (r.ms / 1000.0); };
  // The faster GEMM row of a dtype (fp32-blas: fp32's), or null.
  auto peak_of = [&](const std::string& network_dtype) -> const Row* {
    const std::string dtype = network_dtype == kFp32Blas ? "fp32" : network_dtype;
    const Row* best = nullptr;
    for (const Row& r : rows) {
      if (r.ok && IsGemm(r.net) && r.dtype == dtype && (best == nullptr || gflops(r) > gflops(*best))) best = &r;
    }
    return best;
  };
  std::printf("| network | batch | dtype | ms / image | GFLOP / image | GFLOP/s | %% of GEMM peak | peak RSS (MB) |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    if (!r.ok) {
      std::printf("| %s | %d | %s | failed | | | | |\n", NetLabel(r.net).c_str(), r.batch, r.dtype.c_str());
      continue;
    }
    const Row* peak = peak_of(r.dtype);
    char fraction[32] = "";
    if (peak != nullptr) std::snprintf(fraction, sizeof(fraction), "%.0f %%", 100.0 * gflops(r) / gflops(*peak));
    std::printf("| %s | %d | %s | %.1f | %.2f | %.0f | %s | %.0f |\n", NetLabel(r.net).c_str(), r.batch,
                r.dtype.c_str(), r.ms, r.gflop, gflops(r), fraction, r.rss);
  }
  const int big = *std::max_element(batch_list.begin(), batch_list.end());
  for (const std::string& dtype : dtype_list) {
    if (const Row* r = find("vit_l", 1, dtype)) {
      std::printf("ViT-L/14 query (batch 1, %s): %.0f ms (target <= 200 ms)\n", dtype.c_str(), r->ms);
    }
    if (const Row* r = find("vit_l", big, dtype)) {
      std::printf("ViT-L/14 162 templates (batch %d, %s): %.1f s (target <= 30 s)\n", big, dtype.c_str(),
                  162 * r->ms / 1000.0);
    }
    if (const Row* r = find("vit_s", 1, dtype)) {
      std::printf("ViT-S/14 query (batch 1, %s): %.0f ms\n", dtype.c_str(), r->ms);
    }
    const Row* peak = peak_of(dtype);
    const Row* vit = find("vit_l", 1, dtype);
    if (peak != nullptr && vit != nullptr) {
      std::printf("ViT-L/14 batch 1 at this machine's %s GEMM peak (%.0f GFLOP/s) would take %.0f ms\n",
                  dtype.c_str(), gflops(*peak), 1000.0 * vit->gflop / gflops(*peak));
    }
  }
}

}  // namespace

int RunBenchNets(int argc, char** argv) {
  CLI::App app{
      "Benchmark F_ae (DINOv2 ViT) and F_ist (ISTNet ResNet) on random-init weights (no weight file needed): "
      "ms per 224x224 image, peak RSS and achieved GFLOP/s for each network, batch size and dtype, and the "
      "fraction of this machine's measured matrix-multiply peak (a GEMM row per dtype). Each configuration "
      "runs in its own process."};
  std::string archs = "vit_l,vit_s";
  std::string batches = "1,8";
  std::string dtypes = "fp32,bf16";
  bool no_ist = false;
  bool no_peak = false;
  int iters = 3;
  int threads = 0;
  std::string single;
  app.add_option("--arch", archs, "comma-separated F_ae presets: vit_tiny, vit_s, vit_b, vit_l, vit_g")
      ->capture_default_str();
  app.add_option("--batch", batches, "comma-separated batch sizes")->capture_default_str();
  app.add_option("--dtype", dtypes,
                 "comma-separated dtypes: fp32, bf16, fp32-blas (float32 with the linear layers on LibTorch's BLAS, "
                 "--torch-linear, instead of oneDNN)")
      ->capture_default_str();
  app.add_flag("--no-ist", no_ist, "skip F_ist (ISTNet backbone, official widths)");
  app.add_flag("--no-peak", no_peak,
               "skip the GEMM peak rows (2048x1024x4096 by torch::mm per dtype and by oneDNN's dnnl_sgemm for fp32, "
               "the best of 4 x --iters passes of 4 products; each network row is reported as a percentage of the "
               "faster one of its dtype)");
  app.add_option("--iters", iters, "timed passes per configuration after one warm-up (median reported)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--threads", threads, "intra-op threads (0 = all cores)")->capture_default_str();
  app.add_option("--single", single, "internal: run one configuration NET:BATCH:DTYPE and print its RESULT line")
      ->group("");
  CLI11_PARSE(app, argc, argv);

  if (!single.empty()) {
    const size_t a = single.find(':'), b = single.rfind(':');
    GP_CHECK(a != std::string::npos && b != a) << "--single expects NET:BATCH:DTYPE, got '" << single << "'";
    return RunSingle(single.substr(0, a), std::stoi(single.substr(a + 1, b - a - 1)), single.substr(b + 1), iters,
                     threads);
  }

  std::vector<std::string> nets = Split(archs);
  for (const std::string& n : nets) AeNetArchitecture::Preset(n);  // validates the names
  if (!no_ist) nets.push_back("ist");
  std::vector<int> batch_list;
  for (const std::string& b : Split(batches)) {
    int value = 0;
    try {
      value = std::stoi(b);
    } catch (const std::exception&) {
      GP_THROW() << "--batch: '" << b << "' is not an integer";
    }
    GP_CHECK(value > 0) << "--batch: " << value << " must be > 0";
    batch_list.push_back(value);
  }
  const std::vector<std::string> dtype_list = Split(dtypes);
  for (const std::string& d : dtype_list) {
    GP_CHECK(d == "fp32" || d == "bf16" || d == kFp32Blas) << "--dtype: unknown '" << d << "' (fp32, bf16, fp32-blas)";
  }

  std::vector<Row> rows;
  if (!no_peak) {
    const bool fp32 = std::find(dtype_list.begin(), dtype_list.end(), "fp32") != dtype_list.end() ||
                      std::find(dtype_list.begin(), dtype_list.end(), kFp32Blas) != dtype_list.end();
    const bool bf16 = std::find(dtype_list.begin(), dtype_list.end(), "bf16") != dtype_list.end();
    std::vector<std::string> gemm_dtypes;
    if (fp32) gemm_dtypes.push_back("fp32");
    if (bf16) gemm_dtypes.push_back("bf16");
    rows = RunConfigurations({kGemmTorch}, {4}, gemm_dtypes, iters, threads);
    if (fp32) {
      const std::vector<Row> dnnl = RunConfigurations({kGemmDnnl}, {4}, {"fp32"}, iters, threads);
      rows.insert(rows.end(), dnnl.begin(), dnnl.end());
    }
  }
  const std::vector<Row> net_rows = RunConfigurations(nets, batch_list, dtype_list, iters, threads);
  rows.insert(rows.end(), net_rows.begin(), net_rows.end());
  PrintRows(rows, batch_list, dtype_list);
  for (const Row& r : rows) {
    if (!r.ok) return 1;
  }
  return 0;
}

}  // namespace gigapose
