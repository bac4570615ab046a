// gigapose bench-nets: speed of F_ae (DINOv2 ViT) and F_ist (ISTNet backbone) on random-init weights.
//
// Each (network, batch, dtype) configuration runs in its own child process (this binary, hidden option
// --single) so that its peak RSS is its own; the parent prints one table.

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <CLI/CLI.hpp>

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

std::string NetLabel(const std::string& net) {
  if (net == "ist") return "F_ist ResNet";
  return "F_ae " + net;
}

// Runs one configuration in this process; prints "RESULT <ms/image> <peak MB> <GFLOP/image>".
int RunSingle(const std::string& net, int batch, const std::string& dtype, int iters, int threads) {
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
  GP_CHECK(dtype == "fp32" || dtype == "bf16") << "unknown dtype '" << dtype << "' (fp32, bf16)";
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
  pass();  // warm-up
  std::vector<double> ms;
  for (int i = 0; i < iters; ++i) {
    Timer timer;
    pass();
    ms.push_back(timer.ElapsedMs());
  }
  std::sort(ms.begin(), ms.end());
  const double median = ms[ms.size() / 2];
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

// The Markdown table of `rows`, then the GigaPose-scale numbers (targets from the issue, 2 cores).
void PrintRows(const std::vector<Row>& rows, const std::vector<int>& batch_list,
               const std::vector<std::string>& dtype_list) {
  std::printf("| network | batch | dtype | ms / image | GFLOP / image | GFLOP/s | peak RSS (MB) |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    if (!r.ok) {
      std::printf("| %s | %d | %s | failed | | | |\n", NetLabel(r.net).c_str(), r.batch, r.dtype.c_str());
      continue;
    }
    std::printf("| %s | %d | %s | %.1f | %.2f | %.0f | %.0f |\n", NetLabel(r.net).c_str(), r.batch, r.dtype.c_str(),
                r.ms, r.gflop, r.gflop / (r.ms / 1000.0), r.rss);
  }
  auto find = [&](const std::string& net, int batch, const std::string& dtype) -> const Row* {
    for (const Row& r : rows) {
      if (r.ok && r.net == net && r.batch == batch && r.dtype == dtype) return &r;
    }
    return nullptr;
  };
  const int big = *std::max_element(batch_list.begin(), batch_list.end());
  for (const std::string& dtype : dtype_list) {
    if (const Row* r = find("vit_l", 1, dtype)) {
      std::printf("ViT-L/14 query (batch 1, %s): %.0f ms (target <= 400 ms)\n", dtype.c_str(), r->ms);
    }
    if (const Row* r = find("vit_l", big, dtype)) {
      std::printf("ViT-L/14 162 templates (batch %d, %s): %.1f s (target <= 45 s)\n", big, dtype.c_str(),
                  162 * r->ms / 1000.0);
    }
    if (const Row* r = find("vit_s", 1, dtype)) {
      std::printf("ViT-S/14 query (batch 1, %s): %.0f ms (target <= 50 ms)\n", dtype.c_str(), r->ms);
    }
  }
}

}  // namespace

int RunBenchNets(int argc, char** argv) {
  CLI::App app{
      "Benchmark F_ae (DINOv2 ViT) and F_ist (ISTNet ResNet) on random-init weights (no weight file needed): "
      "ms per 224x224 image, peak RSS and achieved GFLOP/s for each network, batch size and dtype. Each "
      "configuration runs in its own process."};
  std::string archs = "vit_l,vit_s";
  std::string batches = "1,8";
  std::string dtypes = "fp32,bf16";
  bool no_ist = false;
  int iters = 3;
  int threads = 0;
  std::string single;
  app.add_option("--arch", archs, "comma-separated F_ae presets: vit_tiny, vit_s, vit_b, vit_l, vit_g")
      ->capture_default_str();
  app.add_option("--batch", batches, "comma-separated batch sizes")->capture_default_str();
  app.add_option("--dtype", dtypes, "comma-separated dtypes: fp32, bf16")->capture_default_str();
  app.add_flag("--no-ist", no_ist, "skip F_ist (ISTNet backbone, official widths)");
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

  const std::vector<Row> rows = RunConfigurations(nets, batch_list, dtype_list, iters, threads);
  PrintRows(rows, batch_list, dtype_list);
  for (const Row& r : rows) {
    if (!r.ok) return 1;
  }
  return 0;
}

}  // namespace gigapose
