#include "core/fe/fe_stage.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/fe/surface_shaping.h"
#include "core/fe/wedge_opening.h"
#include "core/measure/volume_statistics.h"
#include "core/thread_pool.h"

namespace mmt {

absl::StatusOr<std::vector<FeLevelMesh>> TetrahedralizeLevels(
    const InterfaceMesh& surface, const std::vector<SimplifyLevel>& levels,
    const FeMeshOptions& options, const ExecutionContext& context) {
  std::vector<FeLevelMesh> out;
  const size_t n = levels.empty() ? 1 : levels.size();
  for (size_t i = 0; i < n; ++i) {
    if (absl::Status s = context.CheckContinue(); !s.ok()) return s;
    context.ReportProgress("tetrahedralize", static_cast<double>(i) / static_cast<double>(n));
    FeLevelMesh fe;
    const InterfaceMesh* mesh = &surface;
    if (!levels.empty()) {
      fe.level = static_cast<int32_t>(i + 1);
      fe.fraction = levels[i].fraction;
      fe.target_triangles = levels[i].target_triangles;
      mesh = &levels[i].mesh;
    }
    const auto start = std::chrono::steady_clock::now();
    absl::StatusOr<VolumeMesh> tets = TetrahedralizeInterfaceMesh(*mesh, options);
    if (!tets.ok()) {
      if (levels.empty()) return tets.status();
      const std::string name = fe.target_triangles > 0
                                   ? absl::StrFormat("%d triangles", fe.target_triangles)
                                   : absl::StrFormat("%g", fe.fraction);
      return absl::Status(tets.status().code(),
                          absl::StrCat("the surface level ", name, ": ", tets.status().message()));
    }
    fe.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    fe.mesh = *std::move(tets);
    out.push_back(std::move(fe));
  }
  context.ReportProgress("tetrahedralize", 1.0);
  return out;
}

absl::StatusOr<int64_t> ShapeLevelsForFe(const InterfaceMesh& reference,
                                         const VolumeGeometry& geometry, double max_distance_mm,
                                         const std::vector<int32_t>& exclude,
                                         const ExecutionContext& context,
                                         std::vector<SimplifyLevel>* levels, int threads) {
  SurfaceShapingOptions o;
  o.threads = threads;
  o.max_distance_mm = max_distance_mm >= 0
                          ? max_distance_mm
                          : 0.5 * std::min({geometry.spacing[0], geometry.spacing[1],
                                            geometry.spacing[2]});
  int64_t flips = 0;
  for (SimplifyLevel& level : *levels) {
    if (absl::Status s = context.CheckContinue(); !s.ok()) return s;
    flips += ShapeSurfaceForFe(&level.mesh, &reference, o).flips;
    WedgeOpeningOptions w;
    w.max_distance_mm = o.max_distance_mm;
    w.exclude = exclude;
    OpenWedgesAndThinGaps(&level.mesh, &reference, w);
  }
  return flips;
}

FeSummary SummarizeFeMesh(const FeLevelMesh& fe, int threads) {
  FeSummary f;
  f.seconds = fe.seconds;
  f.fraction = fe.fraction;
  f.target_triangles = fe.target_triangles;
  // The quantiles (one thread, each tetrahedron's angles again) beside the statistics: the two
  // read the mesh only.
  const double q[2] = {0.01, 0.05};
  std::vector<double> quantiles;
  if (ResolveThreadCount(threads) > 1) {
    std::thread beside([&] { quantiles = TetMinDihedralQuantiles(fe.mesh, q); });
    f.volume = ComputeVolumeStatistics(fe.mesh, threads);
    beside.join();
  } else {
    f.volume = ComputeVolumeStatistics(fe.mesh, threads);
    quantiles = TetMinDihedralQuantiles(fe.mesh, q);
  }
  f.min_dihedral_p1_deg = quantiles[0];
  f.min_dihedral_p5_deg = quantiles[1];
  return f;
}

}  // namespace mmt
