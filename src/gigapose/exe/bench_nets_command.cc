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
#include <torch/torch.h>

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
constexpr const char* kGemm = "gemm";

std::string NetLabel(const std::string& net) {
  if (net == "ist") return "F_ist ResNet";
  if (net == kGemm) return "GEMM peak (torch::mm " + std::to_string(kGemmM) + "x" + std::to_string(kGemmK) + "x" +
                           std::to_string(kGemmN) + ")";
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

// The GEMM peak row: torch::mm (oneDNN / OpenBLAS, whichever LibTorch dispatches to) on the shape above, in the
// dtype the networks use; "batch" is the number of products per timed pass. Prints a RESULT line per product.
int RunGemm(int batch, const std::string& dtype, int iters, int threads) {
  at::set_num_threads(threads > 0 ? threads : std::max(1u, std::thread::hardware_concurrency()));
  const auto type = dtype == "bf16" ? torch::kBFloat16 : torch::kFloat32;
  torch::manual_seed(0);
  const torch::Tensor a = torch::randn({kGemmM, kGemmK}).to(type);
  const torch::Tensor b = torch::randn({kGemmK, kGemmN}).to(type);
  torch::NoGradGuard no_grad;
  const double median = MedianMs(iters, [&]() {
    for (int i = 0; i < batch; ++i) torch::mm(a, b);
  });
  std::printf("RESULT %.3f %.1f %.4f\n", median / batch, PeakRssMb(), 2.0 * kGemmM * kGemmK * kGemmN / 1e9);
  return 0;
}

// Runs one configuration in this process; prints "RESULT <ms/image> <peak MB> <GFLOP/image>".
int RunSingle(const std::string& net, int batch, const std::string& dtype, int iters, int threads) {
  GP_CHECK(dtype == "fp32" || dtype == "bf16") << "unknown dtype '" << dtype << "' (fp32, bf16)";
  if (net == kGemm) return RunGemm(batch, dtype, iters, threads);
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
  std::printf("| network | batch | dtype | ms / image | GFLOP / image | GFLOP/s | %% of GEMM peak | peak RSS (MB) |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    if (!r.ok) {
      std::printf("| %s | %d | %s | failed | | | | |\n", NetLabel(r.net).c_str(), r.batch, r.dtype.c_str());
      continue;
    }
    const Row* peak = find(kGemm, 1, r.dtype);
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
    const Row* peak = find(kGemm, 1, dtype);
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
  app.add_option("--dtype", dtypes, "comma-separated dtypes: fp32, bf16")->capture_default_str();
  app.add_flag("--no-ist", no_ist, "skip F_ist (ISTNet backbone, official widths)");
  app.add_flag("--no-peak", no_peak,
               "skip the GEMM peak rows (torch::mm 2048x1024x4096 per dtype; each network row is reported as a "
               "percentage of them)");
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
  for (const std::string& d : dtype_list) GP_CHECK(d == "fp32" || d == "bf16") << "--dtype: unknown '" << d << "'";

  std::vector<Row> rows;
  if (!no_peak) rows = RunConfigurations({kGemm}, {1}, dtype_list, iters, threads);
  const std::vector<Row> net_rows = RunConfigurations(nets, batch_list, dtype_list, iters, threads);
  rows.insert(rows.end(), net_rows.begin(), net_rows.end());
  PrintRows(rows, batch_list, dtype_list);
  for (const Row& r : rows) {
    if (!r.ok) return 1;
  }
  return 0;
}

}  // namespace gigapose
