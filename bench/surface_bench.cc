// Times the surface extraction in-process (read excluded), and reports peak memory.
//   surface_bench VOLUME --threads N --repeat R   JSON line with best/median seconds, sizes
//   surface_bench VOLUME --peak                   one run; JSON with peak RSS and sizes
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "core/execution_context.h"
#include "core/io/image_io.h"
#include "core/mesh_pipeline.h"

namespace {

// Peak resident set of this process image (VmHWM; unlike getrusage's ru_maxrss it does not
// inherit the peak of the process that exec'd us).
double PeakRssBytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) * 1024.0;
  }
  return 0.0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: surface_bench VOLUME [--threads N] [--repeat R] [--peak]\n");
    return 2;
  }
  int threads = 1, repeat = 5;
  bool peak = false;
  for (int a = 2; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--threads") && a + 1 < argc) threads = std::atoi(argv[++a]);
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::atoi(argv[++a]);
    if (!std::strcmp(argv[a], "--peak")) peak = true;
  }
  absl::StatusOr<mmt::LabelVolume> volume = mmt::ReadLabelVolume(argv[1]);
  if (!volume.ok()) {
    std::fprintf(stderr, "%s\n", std::string(volume.status().message()).c_str());
    return 1;
  }
  const double input_bytes = static_cast<double>(volume->bytes().size());
  const double rss_before = PeakRssBytes();
  mmt::MeshOptions options;
  options.threads = threads;
  std::vector<double> seconds;
  size_t vertices = 0, triangles = 0;
  for (int r = 0; r < (peak ? 1 : repeat); ++r) {
    mmt::ExecutionContext context;
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<mmt::MeshResult> result = mmt::MeshVolume(*volume, options, context);
    const auto t1 = std::chrono::steady_clock::now();
    if (!result.ok()) {
      std::fprintf(stderr, "%s\n", std::string(result.status().message()).c_str());
      return 1;
    }
    seconds.push_back(std::chrono::duration<double>(t1 - t0).count());
    vertices = result->surface.num_vertices();
    triangles = result->surface.num_triangles();
  }
  const double output_bytes = vertices * (sizeof(mmt::Vec3) + sizeof(mmt::GridPoint)) +
                              triangles * (sizeof(mmt::Triangle) + sizeof(mmt::LabelPair));
  std::vector<double> sorted = seconds;
  std::sort(sorted.begin(), sorted.end());
  const auto& d = volume->geometry().dims;
  std::printf(
      "{\"voxels\": %ld, \"threads\": %d, \"first_s\": %.6f, \"best_s\": %.6f, \"median_s\": %.6f, "
      "\"vertices\": %zu, \"triangles\": %zu, \"input_bytes\": %.0f, \"output_bytes\": %.0f, "
      "\"peak_rss_bytes\": %.0f, \"rss_before_mesh_bytes\": %.0f}\n",
      static_cast<long>(d[0] * d[1] * d[2]), threads, seconds.front(), sorted.front(),
      sorted[sorted.size() / 2], vertices, triangles, input_bytes, output_bytes, PeakRssBytes(),
      rss_before);
  return 0;
}
