// Times meshing in-process (reading excluded) and reports sizes and peak memory, as one JSON
// line:
//   mesh_bench VOLUME [--threads N] [--repeat R]     the surface
//   mesh_bench VOLUME --volume [--pure-tets] ...     the volume mesh (air excluded)
//   ... --peak                                        one run, for peak memory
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
    std::fprintf(stderr,
                 "usage: mesh_bench VOLUME [--volume [--pure-tets]] [--threads N] [--repeat R] "
                 "[--peak]\n");
    return 2;
  }
  int threads = 1, repeat = 5;
  bool peak = false, volume_mesh = false, pure = false;
  for (int a = 2; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--threads") && a + 1 < argc) threads = std::atoi(argv[++a]);
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::atoi(argv[++a]);
    if (!std::strcmp(argv[a], "--peak")) peak = true;
    if (!std::strcmp(argv[a], "--volume")) volume_mesh = true;
    if (!std::strcmp(argv[a], "--pure-tets")) pure = true;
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
  options.surface = !volume_mesh;
  options.volume = volume_mesh;
  options.pure_tets = pure;
  std::vector<double> seconds;
  size_t vertices = 0, triangles = 0, elements = 0, volume_vertices = 0;
  double volume_bytes = 0;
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
    const mmt::VolumeMesh& v = result->volume;
    elements = v.num_cells();
    volume_vertices = v.num_vertices();
    volume_bytes = v.num_vertices() * (sizeof(mmt::Vec3) + sizeof(mmt::GridPoint)) +
                   v.tets.size() * (sizeof(mmt::Tetrahedron) + 4) +
                   v.pyramids.size() * (sizeof(mmt::Pyramid) + 4) +
                   v.prisms.size() * (sizeof(mmt::Prism) + 4) +
                   v.face_triangles.size() * (sizeof(mmt::Triangle) + sizeof(mmt::LabelPair)) +
                   v.face_quads.size() * (sizeof(mmt::Quad) + sizeof(mmt::LabelPair));
  }
  const double output_bytes = volume_mesh ? volume_bytes
                                          : vertices * (sizeof(mmt::Vec3) + sizeof(mmt::GridPoint)) +
                                                triangles * (sizeof(mmt::Triangle) + sizeof(mmt::LabelPair));
  std::vector<double> sorted = seconds;
  std::sort(sorted.begin(), sorted.end());
  const auto& d = volume->geometry().dims;
  std::printf(
      "{\"voxels\": %ld, \"threads\": %d, \"first_s\": %.6f, \"best_s\": %.6f, \"median_s\": %.6f, "
      "\"vertices\": %zu, \"triangles\": %zu, \"elements\": %zu, \"volume_vertices\": %zu, "
      "\"input_bytes\": %.0f, \"output_bytes\": %.0f, \"peak_rss_bytes\": %.0f, "
      "\"rss_before_mesh_bytes\": %.0f}\n",
      static_cast<long>(d[0] * d[1] * d[2]), threads, seconds.front(), sorted.front(),
      sorted[sorted.size() / 2], vertices, triangles, elements, volume_vertices, input_bytes,
      output_bytes, PeakRssBytes(), rss_before);
  return 0;
}
